"""The phase monitor in lockstep simulator sessions: a rigid plate is seen, free space is not."""

from __future__ import annotations

from app.backend.engine.config import EngineConfig
from app.backend.session.headless import RunConfig, run_session


def _run(robot: str, scene: str, seed: int) -> dict:
    cfg = RunConfig(
        robot=robot,
        scene=scene,
        method="ddpmi",
        seed=seed,
        target="random",
        render=False,
        max_steps=600,
    )
    result, _ = run_session(cfg, engine_config=EngineConfig(unreachable_window_s=0.0))
    return result


def _overlap(a: list, b: list) -> bool:
    return any(s <= te and e >= ts for s, e in a for ts, te in b)


def test_pressing_on_a_rigid_plate_is_labelled_contact():
    res = _run("cm3", "rigid_flat", 100)
    assert res["contacts_true"], "the sampled target needs contact on the way"
    assert _overlap(res["contacts_detected"], res["contacts_true"])


def test_free_space_has_no_contact_label_after_learning():
    res = _run("endowrist5", "free", 101)
    assert res["converged"] and not res["contacts_true"]
    labels = [p["phase"] for p in res["phases"]]
    assert "contact" not in labels and labels[0] == "learning"
