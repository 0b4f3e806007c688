"""The controller's semantics: invalid-input hold, NaN guard, determinism, solver faults,
limits, probing, convergence hold/resume, configuration changes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.control import (
    ControllerConfig,
    DDPMIController,
    J0Config,
    KeepInRect,
    NoGoRect,
    Overlay,
    paper_config,
    robust_config,
)
from app.control.protocol import STATUSES, Controller

A = np.array([[180.0, -60.0, 90.0], [40.0, 170.0, -70.0]])  # px per rad
P0 = np.array([320.0, 240.0])
LIMITS = (np.full(3, -1.0), np.full(3, 1.0))
STEP = (0.05, 0.05, 0.05)


def tip(theta):
    return (P0 + A @ theta).reshape(1, 2)


def make(cfg=None, limits=LIMITS):
    return DDPMIController(cfg or paper_config(3, STEP), Overlay(), 3, limits=limits)


def drive(ctrl, theta, steps, plant=tip, noise=None):
    """Lockstep loop: the robot reaches each command before the next call."""
    ref = np.array(theta, float)
    outs = []
    for k in range(steps):
        pts = plant(ref)
        if noise is not None:
            pts = pts + noise[k]
        out = ctrl.step(ref, pts, theta_reference=ref)
        ref = ref + out.dtheta
        outs.append(out)
    return ref, outs


def test_implements_the_protocol_and_statuses():
    ctrl = make()
    assert isinstance(ctrl, Controller)
    out = ctrl.step(np.zeros(3), tip(np.zeros(3)))
    assert out.status == "no_goal" and out.status in STATUSES
    assert not np.any(out.dtheta)


def test_paper_config_is_the_paper():
    c = paper_config(3, STEP)
    assert (c.beta, c.eps, c.filter_lambda, c.period_s) == (0.7, 1.0, 2.0, 1 / 15)
    assert c.j0 == J0Config(mode="ones", scale=1.0)
    assert (c.gate_fraction, c.reject_ratio, c.damping, c.stall_reprobe) == (0, 0, 0, False)
    assert c.step_max == STEP and c.step_min is None
    assert c.filter_alpha == pytest.approx(1 - math.exp(-2 / 15))
    with pytest.raises(ValueError, match="entries"):
        paper_config(2, STEP)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"beta": 1.5}, "beta"),
        ({"step_max": (0.1, -0.1)}, "step_max"),
        ({"step_min": (0.1,)}, "step_min"),
        ({"filter_lambda": 0.0}, "filter_lambda"),
        ({"gate_fraction": 0.1}, "step_max"),
        ({"j0": J0Config(mode="probe")}, "probe"),
        ({"qp_backend": "osqp"}, "qp_backend"),
    ],
)
def test_bad_config_is_a_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig(**kwargs)


def test_invalid_features_hold_without_touching_filter_or_jacobian():
    ctrl = make()
    ctrl.set_goal(np.array([400.0, 200.0]))
    theta, _ = drive(ctrl, np.zeros(3), 20)
    before = ctrl.state
    lost = np.full((1, 2), np.nan)
    for kwargs in ({"points": lost}, {"points": tip(theta), "valid": np.array([False])}):
        out = ctrl.step(theta, theta_reference=theta, **kwargs)
        assert out.status == "hold_invalid" and not np.any(out.dtheta)
        s = ctrl.state
        assert np.array_equal(s.J, before.J) and np.array_equal(s.theta_f, before.theta_f)
        assert np.array_equal(s.gamma_f, before.gamma_f) and s.last_update is None
    bad_theta = theta.copy()
    bad_theta[1] = np.inf
    assert ctrl.step(bad_theta, tip(theta)).status == "hold_invalid"
    # the robot moved a lot meanwhile: the next valid frame re-bases instead of a jump update
    moved = theta + np.array([0.3, -0.2, 0.1])
    out = ctrl.step(moved, tip(moved), theta_reference=moved)
    assert out.status == "ok" and ctrl.state.last_update is None
    assert np.array_equal(ctrl.state.J, before.J)
    assert np.isfinite(ctrl.state.J).all()


def test_rebase_skips_one_update_and_keeps_the_jacobian():
    ctrl = make()
    ctrl.set_goal(np.array([400.0, 200.0]))
    theta, _ = drive(ctrl, np.zeros(3), 10)
    J = ctrl.state.J
    ctrl.rebase()
    moved = theta + 0.04
    ctrl.step(moved, tip(moved), theta_reference=moved)
    assert ctrl.state.last_update is None and np.array_equal(ctrl.state.J, J)
    again = moved + 0.04
    ctrl.step(again, tip(again), theta_reference=again)
    assert ctrl.state.last_update is not None and ctrl.state.last_update.applied


def test_bad_shapes_raise_and_keep_the_state():
    ctrl = make()
    with pytest.raises(ValueError, match="theta"):
        ctrl.step(np.zeros(2), tip(np.zeros(3)))
    with pytest.raises(ValueError, match="points"):
        ctrl.step(np.zeros(3), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="gamma_d"):
        ctrl.set_goal(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="J must"):
        ctrl.set_jacobian(np.ones((3, 2)))
    with pytest.raises(ValueError, match="lower <= upper"):
        DDPMIController(paper_config(3, STEP), Overlay(), 3, limits=(np.ones(3), np.zeros(3)))
    assert ctrl.state.gamma_d is None and np.array_equal(ctrl.jacobian, np.ones((2, 3)))


def run_recorded(seed):
    """A session with noise, lost frames, probing, a constraint and a goal change."""
    rng = np.random.default_rng(seed)
    cfg = dataclasses.replace(robust_config(3, STEP), damping=1e-3)
    ctrl = make(cfg)
    ctrl.set_feature_constraints([KeepInRect((0.0, 0.0, 640.0, 480.0), margin_px=10.0)])
    ctrl.set_goal(np.array([400.0, 200.0]))
    theta, trace = np.zeros(3), []
    for k in range(300):
        if k == 150:
            ctrl.set_goal(np.array([250.0, 300.0]))
        pts = tip(theta) + rng.normal(0, 0.3, (1, 2))
        valid = np.array([rng.random() > 0.05])
        out = ctrl.step(theta, pts, valid=valid, theta_reference=theta)
        theta = theta + out.dtheta
        trace.append((out.dtheta.copy(), out.status, ctrl.state.J.copy()))
    return trace


def test_same_inputs_give_bit_identical_outputs():
    a, b = run_recorded(3), run_recorded(3)
    statuses = {s for _, s, _ in a}
    assert {"probing", "ok", "hold_invalid"} <= statuses
    for (d1, s1, J1), (d2, s2, J2) in zip(a, b, strict=True):
        assert s1 == s2
        assert d1.tobytes() == d2.tobytes() and J1.tobytes() == J2.tobytes()


def test_solver_failures_are_counted_then_fault():
    ctrl = make(dataclasses.replace(paper_config(3, STEP), max_consecutive_solver_failures=3))
    ctrl.set_goal(np.array([400.0, 200.0]))
    ctrl.set_joint_constraints(np.array([[1.0, 0.0, 0.0]]), np.array([-1.0]))  # infeasible
    theta = np.zeros(3)
    statuses = [ctrl.step(theta, tip(theta)).status for _ in range(4)]
    assert statuses == ["solver_failed", "solver_failed", "fault_solver", "fault_solver"]
    assert ctrl.state.consecutive_solver_failures == 4
    assert "failed" in ctrl.state.reason
    ctrl.set_joint_constraints(None, None)
    assert ctrl.step(theta, tip(theta)).status == "ok"
    assert ctrl.state.consecutive_solver_failures == 0


def test_commands_never_leave_the_joint_limits():
    ctrl = make()
    ctrl.set_goal(np.array([2000.0, -900.0]))  # unreachable inside the limits
    ref = np.zeros(3)
    for _ in range(400):
        out = ctrl.step(ref, tip(ref), theta_reference=ref)
        ref = ref + out.dtheta
        assert (ref >= LIMITS[0]).all() and (ref <= LIMITS[1]).all()
        assert (np.abs(out.dtheta) <= np.array(STEP) + 1e-15).all()
    assert np.isclose(np.abs(ref), 1.0).any()  # it did push against a limit


def probe_config(settle=1):
    return dataclasses.replace(
        paper_config(3, STEP), j0=J0Config(mode="probe", probe_settle_calls=settle)
    )


@pytest.mark.parametrize("settle", [0, 1, 3])
def test_probing_measures_the_linear_plant_exactly(settle):
    ctrl = make(probe_config(settle))
    start = np.array([0.2, 0.99, -0.99])  # joints 2 and 3 at a limit: δ flips sign
    ctrl.set_goal(np.array([400.0, 200.0]))
    ref, outs = drive(ctrl, start, 3 * (2 + 2 * settle) + 1)
    assert [o.status for o in outs[:-1]] == ["probing"] * (3 * (2 + 2 * settle))
    assert outs[-1].status == "ok"
    assert np.allclose(ctrl.state.J, A, rtol=1e-9)
    moves = np.array([o.dtheta for o in outs[:-1]])
    assert np.count_nonzero(moves, axis=1).max() == 1  # one joint at a time
    assert np.allclose(moves.sum(axis=0), 0.0)  # back at the start
    assert moves[:, 1].min() < 0 and moves[:, 2].max() > 0  # away from the limits


def test_probing_is_robust_to_a_lagging_robot():
    # the robot only covers 60 % of the remaining distance per period (and the camera sees
    # the robot where it is): columns use measured motion, so they stay exact
    ctrl = make(probe_config(settle=3))
    ctrl.set_goal(np.array([400.0, 200.0]))
    cmd, theta = np.zeros(3), np.zeros(3)
    for _ in range(3 * 8 + 1):
        out = ctrl.step(theta, tip(theta), theta_reference=cmd)
        cmd = cmd + out.dtheta
        theta = theta + 0.6 * (cmd - theta)
    assert out.status == "ok" and not ctrl.state.probing
    assert np.allclose(ctrl.state.J, A, rtol=1e-6)


def test_probe_waits_for_a_goal_and_for_valid_frames():
    ctrl = make(probe_config())
    assert ctrl.step(np.zeros(3), tip(np.zeros(3))).status == "no_goal"
    assert ctrl.state.probing
    ctrl.set_goal(np.array([400.0, 200.0]))
    first = ctrl.step(np.zeros(3), tip(np.zeros(3)))
    assert first.status == "probing" and first.dtheta[0] == STEP[0]
    held = ctrl.step(first.dtheta, np.full((1, 2), np.nan))
    assert held.status == "hold_invalid"


def test_converged_holds_and_resumes_when_the_error_grows():
    ctrl = make(probe_config())
    ctrl.set_goal(np.array([400.0, 200.0]))
    ref, outs = drive(ctrl, np.zeros(3), 400)
    assert outs[-1].status == "converged" and ctrl.state.converged
    assert np.linalg.norm(tip(ref)[0] - [400.0, 200.0]) <= 1.0
    J_conv = ctrl.state.J
    out = None
    for _ in range(3):  # no learning while holding
        out = ctrl.step(ref, tip(ref), theta_reference=ref)
    assert out.status == "converged" and np.array_equal(ctrl.state.J, J_conv)
    pushed = ref + np.array([0.1, 0.0, 0.0])  # someone pushes the robot away
    statuses = [ctrl.step(pushed, tip(pushed), theta_reference=pushed).status for _ in range(30)]
    assert "ok" in statuses


def test_set_config_keeps_the_jacobian_unless_j0_changes():
    ctrl = make()
    ctrl.set_goal(np.array([400.0, 200.0]))
    drive(ctrl, np.zeros(3), 30)
    learned = ctrl.state.J
    ctrl.set_config(dataclasses.replace(ctrl.config, beta=0.3, filter_lambda=4.0))
    assert np.array_equal(ctrl.state.J, learned) and ctrl.config.beta == 0.3
    ctrl.set_config(dataclasses.replace(ctrl.config, j0=J0Config(mode="scaled", scale=100.0)))
    assert np.array_equal(ctrl.state.J, np.full((2, 3), 100.0))
    with pytest.raises(ValueError, match="step_max"):
        ctrl.set_config(dataclasses.replace(ctrl.config, step_max=(0.1, 0.1)))
    ctrl.set_jacobian(A)
    assert np.array_equal(ctrl.jacobian, A)
    ctrl.reset()
    assert np.array_equal(ctrl.jacobian, np.full((2, 3), 100.0))
    assert ctrl.state.gamma_d is not None and ctrl.state.step_index == 0


def test_state_is_a_snapshot():
    ctrl = make()
    ctrl.set_goal(np.array([400.0, 200.0]))
    drive(ctrl, np.zeros(3), 5)
    s = ctrl.state
    s.J[:] = 0.0
    s.gamma_d[:] = 0.0
    assert np.any(ctrl.state.J) and ctrl.state.gamma_d[0] == 400.0
    assert s.ymm >= 0.0 and s.step_index == 5 and s.lb is not None


def test_no_go_region_is_never_entered():
    # the straight line from start to goal crosses the rectangle; with Ĵ from probing the
    # real tip goes around it
    ctrl = make(dataclasses.replace(probe_config(), stall_reprobe=True))
    start = np.zeros(3)
    goal = tip(np.array([0.5, 0.0, 0.0]))[0]
    mid = (tip(start)[0] + goal) / 2
    rect = (mid[0] - 15, mid[1] - 15, mid[0] + 15, mid[1] + 15)
    ctrl.set_feature_constraints([NoGoRect(rect, margin_px=2.0)])
    ctrl.set_goal(goal)
    ref = start.copy()
    for _ in range(800):
        out = ctrl.step(ref, tip(ref), theta_reference=ref)
        ref = ref + out.dtheta
        u, v = tip(ref)[0]
        assert not (rect[0] < u < rect[2] and rect[1] < v < rect[3]), (u, v)
    assert np.linalg.norm(tip(ref)[0] - goal) <= 1.0  # and it still got there
    with pytest.raises(TypeError):
        ctrl.set_feature_constraints([object()])
