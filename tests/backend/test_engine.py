"""The session engine on the real simulator: convergence, E-stop, faults, bad input, teleop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState, Phase

from .conftest import ready


def _run(engine, steps: int, until=None):
    recs = []
    for _ in range(steps):
        recs.append(engine.step())
        if until is not None and until(recs[-1]):
            break
    return recs


def _converged(rec) -> bool:
    return rec.state is EngineState.CONVERGED


@pytest.mark.parametrize(("robot", "seed"), [("endowrist5", 0), ("cm3", 1)])
def test_converges_in_free_space_through_rendered_frames(engine_factory, robot, seed):
    """Rendered camera + colour tracker (not ground truth), paper config (J0 all ones)."""
    engine = engine_factory(robot, "free", seed=seed, render=True, method="paper")
    ready(engine)
    assert engine.state is EngineState.HOMED
    assert engine.controller_config.j0.mode == "ones"
    u, v = engine.parts.world.sample_target(np.random.default_rng([seed, 11]))
    assert engine.submit_wait(c.SetTarget(u=u, v=v, source="test")).ok
    assert engine.submit_wait(c.Start(source="test")).ok
    recs = _run(engine, 700, _converged)
    last = recs[-1]
    assert last.state is EngineState.CONVERGED, f"EDE {last.ede:.2f} after {len(recs)} steps"
    assert last.ede <= engine.controller_config.eps
    assert all(r.frame is not None for r in recs)
    tip = engine.parts.roles["tip"][0]
    err = [np.linalg.norm(r.points[tip] - r.true_points[tip]) for r in recs if r.points_valid[tip]]
    assert np.mean(err) < 3.0  # the tracker, not the truth, closed the loop
    phases = {r.phase for r in recs}
    assert Phase.LEARNING in phases and Phase.CONVERGED in phases
    assert np.linalg.norm(last.true_points[tip] - [u, v]) < 3.0


def test_estop_holds_within_one_period_and_needs_enable(engine_factory):
    engine = engine_factory("endowrist5", "free")
    ready(engine)
    engine.submit_wait(c.SetTarget(u=40, v=200, source="test"))
    engine.submit_wait(c.Start(source="test"))
    moving = _run(engine, 30)
    assert any(np.any(r.dtheta != 0) for r in moving)
    fut = engine.submit(c.EStop(source="someone-else"))  # any source may stop
    assert engine.estopped  # held at once, in the caller's thread, before the loop runs
    engine.step()
    assert fut.result(timeout=1).ok
    held = _run(engine, 20)
    assert engine.state is EngineState.FAULT and engine.estopped
    assert all(np.all(r.dtheta == 0) for r in held)
    sp = np.array([r.theta_ref for r in held])
    assert np.ptp(sp, axis=0).max() == 0.0  # no new setpoint after the stop
    theta = np.array([r.theta for r in held[1:]])  # after one control period
    assert np.ptp(theta, axis=0).max() < 1e-6
    assert not engine.submit_wait(c.Start(source="test")).ok
    assert engine.submit_wait(c.Enable(source="test")).ok
    assert engine.state is EngineState.HOMED and not engine.estopped


@pytest.mark.parametrize(
    "cmd",
    [
        c.SetTarget(u=-5, v=10, source="test"),
        c.SetTarget(u=100, v=240, source="test"),
        c.SetTarget(u=math.nan, v=10, source="test"),
        c.SetWaypoints(points=((10, 10), (1e6, 5)), source="test"),
        c.SetCurvature(radius_px=math.inf, source="test"),
        c.SetParams(beta=1.5, source="test"),
        c.SetParams(beta=math.nan, source="test"),
        c.Jog(joint=7, delta=0.1, source="test"),
        c.Jog(joint=0, delta=math.nan, source="test"),
    ],
)
def test_bad_input_is_refused_and_changes_nothing(engine_factory, cmd):
    engine = engine_factory("endowrist5", "free")
    ready(engine)
    assert engine.submit_wait(c.SetTarget(u=100, v=100, source="test")).ok
    before = (engine.goal, engine.state, engine.controller_config)
    res = engine.submit_wait(cmd)
    assert not res.ok and res.code == "invalid" and len(res.message) > 10
    assert (engine.goal, engine.state, engine.controller_config) == before


def test_state_machine_refuses_out_of_order_commands(engine_factory):
    engine = engine_factory("endowrist5", "free")
    assert engine.state is EngineState.DISABLED
    res = engine.submit_wait(c.Start(source="test"))
    assert not res.ok and res.code == "conflict" and "DISABLED" in res.message
    ready(engine)
    res = engine.submit_wait(c.Start(source="test"))
    assert not res.ok and "no goal" in res.message
    recs = _run(engine, 5)
    assert all(np.all(r.dtheta == 0) for r in recs)


def test_arm_fault_stops_the_loop(engine_factory):
    engine = engine_factory("endowrist5", "free")
    ready(engine)
    engine.submit_wait(c.SetTarget(u=60, v=60, source="test"))
    engine.submit_wait(c.Start(source="test"))
    _run(engine, 10)
    arm = engine.parts.arm
    arm.servo_jp(arm.setpoint_js().position + 0.8)  # a jump beyond the tracking tolerance
    assert arm.operating_state().state.value == "FAULT"
    recs = _run(engine, 10)
    assert engine.state is EngineState.FAULT
    assert "FAULT" in engine.fault_reason
    assert all(np.all(r.dtheta == 0) for r in recs)
    assert any(e.kind == "fault" for r in recs for e in r.events)


def test_only_the_controlling_source_moves_the_robot(engine_factory):
    engine = engine_factory("endowrist5", "free")
    assert engine.submit_wait(c.Enable(source="gui:a")).ok
    res = engine.submit_wait(c.SetTarget(u=50, v=50, source="gui:b"))
    assert not res.ok and res.code == "denied" and "read-only" in res.message
    assert engine.goal is None
    assert engine.submit_wait(c.AcquireControl(force=True, source="gui:b")).ok
    assert engine.submit_wait(c.SetTarget(u=50, v=50, source="gui:b")).ok


def test_teleop_jog_is_rate_limited_and_hand_over_is_smooth(engine_factory):
    engine = engine_factory("endowrist5", "free")
    ready(engine)
    step_max = np.array(engine.controller_config.step_max)
    start = engine.parts.arm.setpoint_js().position.copy()
    assert engine.submit_wait(c.Jog(joint="wrist_yaw", delta=0.05, source="test")).ok
    recs = _run(engine, 12)
    assert engine.mode == "teleop"
    cmds = np.array([r.theta_cmd for r in recs])
    assert np.all(np.abs(np.diff(np.vstack([start, cmds]), axis=0)) <= step_max + 1e-12)
    assert engine.parts.arm.setpoint_js().position[1] == pytest.approx(start[1] + 0.05)
    engine.submit_wait(c.SetTarget(u=150, v=90, source="test"))
    engine.submit_wait(c.Start(source="test"))
    engine.submit_wait(c.Jog(joint=0, delta=0.02, source="test"))
    engine.submit_wait(c.SetMode(mode="autonomy", source="test"))
    recs = _run(engine, 20)
    cmds = np.array([r.theta_cmd for r in recs])
    assert np.all(np.abs(np.diff(cmds, axis=0)) <= step_max + 1e-12)  # no jump at hand-over


def test_waypoints_are_visited_in_order(engine_factory):
    engine = engine_factory("endowrist5", "free", method="ddpmi")
    ready(engine)
    rng = np.random.default_rng(3)
    pts = [engine.parts.world.sample_target(rng) for _ in range(2)]
    assert engine.submit_wait(c.SetWaypoints(points=tuple(pts), source="test")).ok
    engine.submit_wait(c.Start(source="test"))
    recs = _run(engine, 1500, _converged)
    assert recs[-1].state is EngineState.CONVERGED
    reached = [e for r in recs for e in r.events if e.kind == "goal" and "reached" in e.message]
    assert len(reached) == 1
    tip = engine.parts.roles["tip"][0]
    assert np.linalg.norm(recs[-1].true_points[tip] - pts[1]) < 3.0


def test_curvature_goal_converges_on_cm3(engine_factory):
    engine = engine_factory("cm3", "free")
    ready(engine)
    assert engine.submit_wait(c.SetCurvature(radius_px=300, source="test")).ok
    engine.submit_wait(c.Start(source="test"))
    recs = _run(engine, 600, _converged)
    assert recs[-1].state is EngineState.CONVERGED
    assert abs(recs[-1].gamma[0] - 300) <= 1.0
    assert recs[-1].goal_kind == "radius"


def test_parameter_change_mid_run_keeps_the_estimate(engine_factory):
    engine = engine_factory("endowrist5", "free")
    ready(engine)
    engine.submit_wait(c.SetTarget(u=40, v=190, source="test"))
    engine.submit_wait(c.Start(source="test"))
    _run(engine, 40)
    J = engine.controller.jacobian
    assert engine.submit_wait(c.SetParams(beta=0.5, eps_px=2.0, source="test")).ok
    assert engine.controller_config.beta == 0.5 and engine.controller.config.eps == 2.0
    np.testing.assert_array_equal(engine.controller.jacobian, J)
    assert engine.submit_wait(c.SetParams(j0_mode="identity", source="test")).ok
    assert not np.array_equal(engine.controller.jacobian, J)  # a new J0 starts a new estimate


def test_step_bound_beyond_a_safe_fraction_of_the_range_is_refused(engine_factory):
    engine = engine_factory("cm3", "free")
    before = engine.controller_config
    res = engine.submit_wait(c.SetParams(step_max=(0.125, 5e-5, 0.02), source="test"))
    assert not res.ok and "tendon" in res.message and "range" in res.message
    assert engine.controller_config == before
    assert engine.submit_wait(c.SetParams(step_max=(1e-4, 1e-4, 0.02), source="test")).ok


def test_choosing_another_robot_takes_its_preset(engine_factory):
    engine = engine_factory("endowrist5", "free")
    assert engine.controller_config.step_max == (0.01, 0.01, 0.02)
    assert engine.submit_wait(c.ChooseSession(robot="cm3", source="test")).ok
    assert engine.parts.robot == "cm3" and engine.controller_config.step_max[0] == 5e-5
    ready(engine)
    engine.submit_wait(c.SetCurvature(radius_px=300, source="test"))
    engine.submit_wait(c.Start(source="test"))
    recs = _run(engine, 20)
    assert engine.state is EngineState.RUNNING and not engine.fault_reason
    assert np.abs(np.array([r.dtheta for r in recs])[:, :2]).max() <= 5e-5
