"""A 200-step simulated session (real MuJoCo, rendered camera, tracker, real engine) is
recorded; ``recompute`` reproduces its Δθ bit for bit; ``rerun-sim`` re-runs its goal."""

from __future__ import annotations

import ast

import numpy as np
import pytest

from app.backend.cli.replay import main as replay_main
from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.recording.config import RecorderConfig
from app.backend.recording.engine_meta import meta_from_engine
from app.backend.recording.reader import load_recording
from app.backend.recording.recompute import recompute
from app.backend.recording.recorder import Recorder
from app.backend.session.factory import build_parts
from app.backend.session.presets import method_config
from app.interfaces.tracker import PointStatus

N_STEPS = 200


class _SwappingSource:
    """The real source, but two goal markers swap places (still flagged OK) on some
    samples and go missing on others: the engine withholds those points from the
    controller, which recompute must reproduce."""

    def __init__(self, inner, tip: int, swap_at: range, lost_at: range) -> None:
        self.inner, self.tip, self.swap_at, self.lost_at, self.n = inner, tip, swap_at, lost_at, 0

    def sample(self):
        s = self.inner.sample()
        if s is None:
            return s
        self.n += 1
        pts, status = np.array(s.points, dtype=float), list(s.status)
        j = self.tip - 1 if self.tip > 0 else self.tip + 1
        if self.n in self.swap_at:
            pts[[self.tip, j]] = pts[[j, self.tip]]
        elif self.n in self.lost_at:
            pts[self.tip], status[self.tip] = np.nan, PointStatus.LOST
        return s._replace(points=pts, status=tuple(status))

    def close(self) -> None:
        self.inner.close()


def _record(directory, steps: int, wrap=None) -> list:
    """Record ``steps`` lockstep steps of endowrist5 (free scene) towards a sampled target."""
    parts, factory = build_parts("sim", "endowrist5", "free", 3)
    if wrap is not None:
        parts.source = wrap(parts)
    cfg = method_config("paper", "endowrist5", len(parts.arm.joint_names))
    engine = SessionEngine(parts, cfg, EngineConfig(method="paper"), factory=factory)
    recorder = Recorder(RecorderConfig(directory=directory, lossless=True))
    records = []
    try:
        recorder.open(meta_from_engine(engine))
        engine.add_sink(recorder)
        u, v = parts.world.sample_target(np.random.default_rng([3, 11]))
        for cmd in (c.Enable(home=True), c.SetTarget(u=float(u), v=float(v)), c.Start()):
            assert engine.submit_wait(cmd).ok
        for _ in range(steps):
            records.append(engine.step())
    finally:
        engine.close()  # closes the recorder's session with the engine's outcome
        recorder.shutdown()
    return records


@pytest.fixture(scope="module")
def sim_recording(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sim") / "session"
    return directory, _record(directory, N_STEPS)


def test_simulated_session_records_every_step(sim_recording):
    directory, records = sim_recording
    rec = load_recording(directory)
    assert rec.complete and rec.problems == []
    assert rec.steps["step"].tolist() == [r.step for r in records]
    assert np.array_equal(rec.array("dtheta"), np.stack([r.dtheta for r in records]))
    assert np.array_equal(rec.steps["ede"], [r.ede for r in records], equal_nan=True)
    assert rec.manifest["robot"] == "endowrist5" and rec.manifest["outcome"]["steps"] == N_STEPS
    assert rec.meta.config["controller"]["beta"] == 0.7
    assert {e.kind for e in rec.events} >= {"goal", "state"}
    frames = sum(1 for _ in rec.iter_frames())
    assert frames == sum(r.frame is not None for r in records) > 100


def test_recompute_reproduces_dtheta_bit_for_bit(sim_recording, capsys):
    directory, records = sim_recording
    res = recompute(load_recording(directory))
    assert res.first is None, res.first
    assert res.steps_compared >= 150
    assert replay_main([str(directory), "--mode", "recompute"]) == 0
    assert "bit for bit" in capsys.readouterr().out


def test_recompute_reports_the_first_divergence(sim_recording):
    directory, records = sim_recording
    rec = load_recording(directory)
    moving = [i for i, r in enumerate(records) if np.any(r.dtheta != 0)]
    k = moving[len(moving) // 2]
    rec.steps.loc[k, "dtheta_1"] = np.nextafter(rec.steps.loc[k, "dtheta_1"], np.inf)
    res = recompute(rec)
    assert res.first is not None and res.first.step == records[k].step
    assert res.first.field == "dtheta" and res.divergences >= 1


def test_rerun_sim_reproduces_the_recorded_outcome(sim_recording, capsys):
    directory, records = sim_recording
    code = replay_main([str(directory), "--mode", "rerun-sim"])
    lines = dict(x.split(":", 1) for x in capsys.readouterr().out.splitlines() if ":" in x)
    want, got = (ast.literal_eval(lines[k].strip()) for k in ("recorded", "re-run"))
    stale = (want["stale_feedback_steps"], got["stale_feedback_steps"])
    if code == 1 and stale[0] != stale[1]:
        pytest.skip(
            f"the engine's wall-clock watchdog held on stale arm feedback {stale} "
            "times (machine too loaded for a repeatable run)"
        )
    assert code == 0, (want, got)
    assert want["converged"] == got["converged"] and want["steps"] == got["steps"]


def test_recompute_follows_the_engine_withholding_bad_points(tmp_path):
    directory = tmp_path / "faulty"

    def wrap(parts):
        tip = parts.roles["tip"][0]
        return _SwappingSource(parts.source, tip, range(40, 43), range(70, 73))

    records = _record(directory, 110, wrap)
    held = [r.step for r in records if r.controller_status == "hold_invalid"]
    assert len(held) >= 4, "the engine held on the swapped and the lost markers"
    swapped_but_valid = [r for r in records if r.step in held and r.points_valid.all()]
    assert swapped_but_valid, "some held steps had every point flagged valid (withheld)"
    res = recompute(load_recording(directory))
    assert res.first is None, res.first
