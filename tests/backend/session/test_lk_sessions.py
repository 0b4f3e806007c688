"""The LK path closed-loop on the bare-metal simulated instrument (no colour bands)."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.presets import method_config
from app.backend.session.video import VideoOptions
from app.backend.tracking import MarkerTracker
from app.interfaces.tracker import PointStatus


def lk_engine(robot: str, scene: str, seed: int = 0) -> SessionEngine:
    factory = sim_factory(SimOptions(render=True, video=VideoOptions(tracker="lk")))
    parts = factory(robot, scene, seed)
    ctrl = method_config("ddpmi", robot, len(parts.arm.joint_names))
    return SessionEngine(parts, ctrl, EngineConfig(method="ddpmi"), factory=factory)


def first_sample(engine: SessionEngine):
    for _ in range(20):
        engine.step()
        sample = engine.latest_sample()
        if sample is not None and sample.frame is not None:
            return sample
    raise AssertionError("no camera sample in 20 steps")


@pytest.mark.parametrize(
    ("robot", "scene", "offset"),
    [
        ("endowrist5", "free", (-14.0, 10.0)),
        ("cm3", "free", (-12.0, -10.0)),
        ("endowrist5", "rigid_flat", (-12.0, 8.0)),
    ],
)
def test_lk_on_bare_metal_converges(robot: str, scene: str, offset: tuple[float, float]) -> None:
    engine = lk_engine(robot, scene)
    try:
        parts = engine.parts
        assert parts.tracker == "lk" and parts.world.appearance == "metal"
        assert engine.submit_wait(c.Enable(home=True, source="test")).ok
        sample = first_sample(engine)
        # the instrument carries no colour marker: the marker tracker finds none of them
        markers = MarkerTracker.from_specs(parts.world.markers).track(sample.frame)
        assert not markers.valid.any()
        assert all(s is PointStatus.OK for s in sample.status)
        tip = sample.points[parts.roles["tip"][0]]
        target = tip + np.array(offset)
        assert engine.submit_wait(c.SetTarget(u=target[0], v=target[1], source="test")).ok
        assert engine.submit_wait(c.Start(source="test")).ok
        for _ in range(450):
            rec = engine.step()
            if rec.state in (EngineState.CONVERGED, EngineState.FAULT):
                break
        assert rec.state is EngineState.CONVERGED, (rec.state, rec.ede, engine.fault_reason)
    finally:
        engine.close()


def test_random_target_with_lk_is_drawn_and_checked_for_the_surface_lk_follows() -> None:
    # LK follows the surface under its first pixels, which turns away from the band centroid
    # as the instrument rolls: with LK the world's true points are that surface, the seed's
    # target is drawn (and checked by the oracle) for it, and the recorded truth is it
    from app.backend.session.headless import RunConfig, run_session

    lk = RunConfig(
        robot="endowrist5",
        scene="free",
        seed=0,
        target="random",
        method="oracle",
        render=False,
        tracker="lk",
        max_steps=600,
    )
    result, records = run_session(lk, keep_records=True)
    assert result["converged"], result
    tip = 3  # the EndoWrist's tip marker (base to tip)
    target = records[0].gamma_d
    assert records[-1].true_points is not None
    assert np.linalg.norm(records[-1].true_points[tip] - target) < 2.0


@pytest.mark.parametrize(("tracker", "surface"), [("lk", True), ("markers", False)])
def test_lk_on_the_simulator_camera_makes_the_surface_the_truth(tracker: str, surface: bool):
    parts = sim_factory(SimOptions(render=False, video=VideoOptions(tracker=tracker)))(
        "endowrist5", "free", 0
    )
    try:
        assert parts.world.tracks_surface is surface
    finally:
        parts.close()


def test_a_repick_moves_the_simulator_truth_to_the_new_points() -> None:
    engine = lk_engine("endowrist5", "free")
    try:
        assert engine.submit_wait(c.Enable(home=True, source="test")).ok
        sample = first_sample(engine)
        world = engine.parts.world
        picked = sample.points + np.array([0.0, 2.0])  # 2 px further along the image column
        assert engine.submit_wait(c.PickPoints(points=[tuple(p) for p in picked], source="test")).ok
        assert np.abs(world.true_points() - picked).max() < 0.5
    finally:
        engine.close()
