"""Tracking faults injected at the feature source: the arm holds within one control period,
the cause is reported, no Broyden update is made from a bad frame, control resumes when the
tracking returns, and a fault longer than the tracking timeout is a FAULT.

(Real occlusion by an obstacle moved into the line of sight: tests/backend/test_tracking_loss.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine import EngineConfig
from app.backend.engine.telemetry import EngineState

from .conftest import converged, events, held, moving, run, start

DROPS = """
robot = "endowrist5"
[camera]
lookat = [0.009, 0.0, -0.003]
distance_m = 0.042
elevation_deg = 30.0
fovy_deg = 45.0
[noise]
frame_drop_rate = 0.3
"""

#: fault -> (controller status while it lasts, words the report contains)
CASES = {
    "lost": ("hold_invalid", "tip"),
    "nan": ("hold_invalid", "not finite"),
    "swap": ("hold_invalid", "implausible jump"),
    "outliers": ("hold_invalid", "implausible jump"),
    "drop": ("no_frame", "no new camera frame"),
}


@pytest.mark.parametrize("fault", list(CASES))
def test_a_bad_frame_holds_reports_learns_nothing_and_resumes(make, fault):
    engine = make("endowrist5", "free", seed=1)
    start(engine)
    before = run(engine, 25)
    assert moving(before)
    engine.parts.source.inject(fault, 6)
    bad = run(engine, 6)
    status, words = CASES[fault]
    assert held(bad), "the arm must hold on the first bad frame"
    assert all(r.controller_status == status for r in bad)
    assert all(not r.jacobian_updated for r in bad)
    for r in bad:  # no Broyden update from a bad frame
        np.testing.assert_array_equal(r.jacobian, before[-1].jacobian)
    sp = np.array([r.theta_cmd for r in bad])
    assert np.ptp(sp, axis=0).max() == 0.0  # no new setpoint while the data are bad
    reports = [e for e in events(bad, "tracking") if e.level == "warning"]
    assert reports and words in reports[0].message, [e.message for e in events(bad)]
    assert engine.state is EngineState.RUNNING
    back = run(engine, 20)
    assert any("back" in e.message for e in events(back, "tracking"))
    if fault != "drop":  # a dropped frame is no bad data: the next frame may teach Ĵ
        assert not back[0].jacobian_updated  # re-based, never learnt as one jump
    assert moving(back), "control resumes when the tracking returns"
    rest = run(engine, 900, converged)
    assert rest[-1].state is EngineState.CONVERGED


@pytest.mark.parametrize("fault", ["lost", "swap", "drop"])
def test_a_fault_longer_than_the_timeout_is_a_fault(make, fault):
    engine = make("endowrist5", "free", seed=2, config=EngineConfig(tracking_timeout_s=0.5))
    start(engine)
    run(engine, 10)
    engine.parts.source.inject(fault, 100)
    recs = run(engine, 14)  # 0.93 s of lockstep time
    assert engine.state is EngineState.FAULT
    reason = engine.fault_reason
    assert ("tracking lost" in reason) or ("no camera frame" in reason), reason
    assert held(recs)


def test_a_persistent_jump_is_accepted_after_the_confirmation_frames(make):
    """A jump that stays (the robot was pushed, the camera bumped) is re-based, not a FAULT."""
    engine = make("endowrist5", "free", seed=3)
    start(engine)
    run(engine, 20)
    src = engine.parts.source
    inner = src.inner
    shift = np.array([15.0, 0.0])

    class Shifted:  # the camera moved: every point 15 px to the right, for good
        def sample(self):
            s = inner.sample()
            return None if s is None else s._replace(points=s.points + shift)

        def close(self):
            inner.close()

    src.inner = Shifted()
    recs = run(engine, 6)
    n = engine.config.jump_confirm_frames
    assert held(recs[: n - 1])
    accepted = [e for e in events(recs, "tracking") if "accepted" in e.message]
    assert accepted and accepted[0].level == "warning"
    assert engine.state is EngineState.RUNNING
    assert moving(run(engine, 10))


def test_a_latency_spike_over_100_ms_holds_reports_and_resumes(make):
    """Frames suddenly two control periods (133 ms) late: stale, so the arm holds."""
    engine = make("endowrist5", "free", seed=4)
    start(engine)
    before = run(engine, 25)
    engine.parts.source.inject("latency", 8, delay=2)
    late = run(engine, 8)
    assert held(late) and all(r.controller_status in ("hold_invalid", "no_frame") for r in late)
    for r in late:
        np.testing.assert_array_equal(r.jacobian, before[-1].jacobian)
    reports = [e.message for e in events(late, "tracking")]
    assert any("ms later than usual" in m for m in reports), reports
    back = run(engine, 20)
    assert any("back" in e.message for e in events(back, "tracking")) and moving(back)


def test_a_steady_one_period_latency_converges_within_the_step_bound(make):
    """A camera that is always one period (67 ms) late is the system's latency, not a fault."""
    engine = make("endowrist5", "free", seed=4)
    engine.parts.source.inject("latency", 10_000, delay=1)
    start(engine)
    recs = run(engine, 900, converged)
    assert recs[-1].state is EngineState.CONVERGED, f"EDE {recs[-1].ede:.2f}"
    step_max = np.array(engine.controller_config.step_max)
    assert all(np.all(np.abs(r.dtheta) <= step_max + 1e-12) for r in recs)
    assert engine.parts.source.corrupted == len(recs)  # every sample came late


def test_random_frame_drops_from_the_scene_noise(tmp_path, make):
    """The simulator's own frame drops (30 %) on rendered frames: holds on drops, converges."""
    scene = tmp_path / "drops.toml"
    scene.write_text(DROPS)
    engine = make("endowrist5", str(scene), seed=5, render=True)
    start(engine)
    recs = run(engine, 900, converged)
    drops = [r for r in recs if r.controller_status == "no_frame"]
    assert len(drops) > 20 and held(drops)
    assert recs[-1].state is EngineState.CONVERGED
