"""Control faults: QP failure, a rank-deficient Ĵ, an unreachable target, joint saturation."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine import EngineConfig
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState

from .conftest import SRC, converged, events, held, moving, ok, run, start

#: an unreachable-goal window short enough for a test (the default is 15 s)
FAST = EngineConfig(unreachable_window_s=3.0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow inside the solvers, by design
@pytest.mark.parametrize("backend", ["daqp", "piqp"])
def test_qp_failures_hold_are_reported_and_fault_after_five(make, backend):
    engine = make("endowrist5", "free", seed=1)
    start(engine)
    ok(engine, c.SetParams(qp_backend=backend, source=SRC))
    run(engine, 20)
    # an overflowing estimate: ĴᵀĴ is not finite, no solver can use it
    engine.controller.set_jacobian(np.full(engine.controller.jacobian.shape, 1e160))
    recs = run(engine, 8)
    assert held(recs)
    failed = [r for r in recs if r.controller_status == "solver_failed"]
    assert len(failed) == 4, [r.controller_status for r in recs]
    warnings = events(recs, "solver")
    assert warnings and warnings[0].level == "warning"
    assert engine.state is EngineState.FAULT
    assert "repeated solver failures" in engine.fault_reason
    assert all(np.isfinite(r.theta_cmd).all() for r in recs)


def test_a_zero_jacobian_stalls_and_is_reported_as_stuck_not_unreachable(make):
    """The paper's controller cannot leave Ĵ = 0 (no step, no learning): the goal is inside
    the workspace, so the report says the controller is stuck; nothing moves."""
    engine = make("endowrist5", "free", seed=2, config=FAST)
    start(engine)  # Ĵ = 0 before the first step: no step, so no motion to learn from
    engine.controller.set_jacobian(np.zeros(engine.controller.jacobian.shape))
    recs = run(engine, 80, lambda r: bool(events([r], "stalled")))
    assert held(recs)
    (ev,) = events(recs, "stalled")
    assert ev.level == "warning" and "no EDE progress for 3 s" in ev.message
    assert "stuck, not the goal" in ev.message and not events(recs, "unreachable")
    assert held(run(engine, 10)) and engine.state is EngineState.RUNNING
    assert np.linalg.matrix_rank(engine.controller.jacobian) == 0


def test_a_rank_deficient_jacobian_is_recovered_by_reprobing(make):
    """Mid-run (the robot still settling) Ĵ = 0 is relearnt from the measured motion, and
    our ``ddpmi`` preset re-probes on a stall: it converges with a full-rank Ĵ."""
    engine = make("endowrist5", "free", seed=2, method="ddpmi")
    start(engine)
    run(engine, 40)
    engine.controller.set_jacobian(np.zeros(engine.controller.jacobian.shape))
    recs = run(engine, 900, converged)
    assert recs[-1].state is EngineState.CONVERGED
    assert np.linalg.matrix_rank(recs[-1].jacobian) == 2


def test_an_unreachable_target_saturates_is_reported_and_holds(make):
    engine = make("endowrist5", "free", seed=3, config=FAST)
    start(engine, target=(2.0, 2.0))  # the image corner: beyond the wrist's range
    recs = run(engine, 600, lambda r: r.state is EngineState.PAUSED)
    assert engine.state is EngineState.PAUSED, f"EDE {recs[-1].ede:.1f}"
    (ev,) = events(recs, "unreachable")
    assert "unreachable" in ev.message and ev.data["ede"] > 10
    lim = engine.parts.arm.joint_limits
    cmds = np.array([r.theta_cmd for r in recs])
    theta = np.array([r.theta for r in recs])
    assert np.all(cmds >= lim.lower) and np.all(cmds <= lim.upper)
    assert np.all(theta >= lim.lower - 1e-9) and np.all(theta <= lim.upper + 1e-9)
    at_limit = np.isclose(cmds[-1], lim.lower) | np.isclose(cmds[-1], lim.upper)
    assert at_limit.any(), "the target drives a joint into its limit (saturation)"
    # the report names the inputs held at a limit, each on the side its command sits at
    names = engine.parts.arm.joint_names
    assert ev.data["at_limit"], ev.message
    for a in ev.data["at_limit"]:
        i = names.index(a["input"])
        bound = lim.upper[i] if a["side"] == "upper" else lim.lower[i]
        assert abs(cmds[-1][i] - bound) <= engine.controller_config.step_max[i]
        assert f"{a['input']} at its {a['side']} limit" in ev.message
    after = run(engine, 15)
    assert held(after) and np.ptp([r.theta_cmd for r in after], axis=0).max() == 0.0
    # the operator tries again: reported again after the window, never pushing past a limit
    ok(engine, c.Resume(source=SRC))
    again = run(engine, 100, lambda r: r.state is EngineState.PAUSED)
    assert engine.state is EngineState.PAUSED and len(events(again, "unreachable")) == 1
    # a reachable goal then converges
    u, v = engine.parts.world.sample_target(np.random.default_rng(8))
    ok(engine, c.SetTarget(u=u, v=v, source=SRC))
    ok(engine, c.Resume(source=SRC))
    recs = run(engine, 900, converged)
    assert moving(recs) and recs[-1].state is EngineState.CONVERGED


def test_the_unreachable_check_can_be_switched_off(make):
    engine = make("endowrist5", "free", seed=3, config=EngineConfig(unreachable_window_s=0.0))
    start(engine, target=(2.0, 2.0))
    recs = run(engine, 300)
    assert engine.state is EngineState.RUNNING and not events(recs, "unreachable")
