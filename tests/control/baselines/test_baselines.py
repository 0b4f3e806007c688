"""Baseline controllers on synthetic plants: convergence, bounds, failure handling, the QP form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.control.baselines import (
    YipCamarilloController,
    model_jacobian,
    oracle_controller,
    pmd_controller,
    yip_config_from,
)
from app.control.baselines.yip2014 import min_effort_problem, min_effort_step, task_step
from app.control.config import paper_config
from app.control.features import Overlay, RadiusOfCurvature
from app.control.step import constrained_step

A = np.array([[220.0, -40.0, 60.0], [30.0, 180.0, -90.0]])  # px per joint unit
P0 = np.array([160.0, 120.0])
STEP = (0.02, 0.02, 0.02)
LIMITS = (np.full(3, -1.0), np.full(3, 1.0))


def _plant(theta: np.ndarray) -> np.ndarray:
    """Tip pixel of a linear plant, ``(1, 2)``."""
    return (P0 + A @ theta).reshape(1, 2)


def _run(ctrl, goal, steps=600, plant=_plant, rng=None, noise=0.0):
    theta = np.zeros(3)
    ctrl.set_goal(np.asarray(goal, float))
    for k in range(steps):
        pts = plant(theta)
        if noise:
            pts = pts + rng.normal(0.0, noise, pts.shape)
        out = ctrl.step(theta, pts)
        if out.status == "converged":
            return k, theta
        assert np.all(np.abs(out.dtheta) <= np.array(STEP) + 1e-12)
        theta = np.clip(theta + out.dtheta, *LIMITS)
    return None, theta


def test_oracle_with_the_true_jacobian_converges_fast():
    cfg = paper_config(3, STEP)
    ctrl = oracle_controller(cfg, Overlay(1), 3, lambda th: A, LIMITS)
    k, _ = _run(ctrl, P0 + A @ np.array([0.3, -0.2, 0.1]))
    assert k is not None and k < 120
    assert ctrl.jacobian_calls >= k
    np.testing.assert_allclose(ctrl.state.J, A)  # β = 0: the provided J is never changed


def test_pmd_with_an_exact_model_converges_and_a_wrong_model_does_worse():
    cfg = paper_config(3, STEP)
    goal = P0 + A @ np.array([0.3, -0.2, 0.1])
    exact = pmd_controller(cfg, Overlay(1), 3, _plant, LIMITS)
    k_exact, _ = _run(exact, goal)
    # a model whose second column points the wrong way (a mis-modelled actuator)
    wrong_A = A * np.array([1.0, -1.0, 1.0])
    wrong = pmd_controller(cfg, Overlay(1), 3, lambda th: (P0 + wrong_A @ th).reshape(1, 2), LIMITS)
    k_wrong, _ = _run(wrong, goal)
    assert k_exact is not None and k_exact < 120
    assert k_wrong is None or k_wrong > k_exact


def test_model_jacobian_chains_the_feature_jacobian():
    rng = np.random.default_rng(1)
    B = rng.normal(0, 50, (6, 3))
    base = np.array([100.0, 100.0, 150.0, 130.0, 200.0, 100.0])

    def pts(th):
        return (base + B @ th).reshape(3, 2)

    feat = RadiusOfCurvature()
    J = model_jacobian(pts, feat, np.full(3, 1e-5))(np.zeros(3))
    h = 1e-6
    fd = np.array(
        [(feat(pts(h * e)).gamma - feat(pts(-h * e)).gamma) / (2 * h) for e in np.eye(3)]
    ).T
    np.testing.assert_allclose(J, fd, rtol=1e-4)


def test_failing_provider_holds_then_faults():
    cfg = paper_config(3, STEP)

    def broken(theta):
        raise RuntimeError("simulator gone")

    ctrl = oracle_controller(cfg, Overlay(1), 3, broken, LIMITS)
    ctrl.set_goal(np.array([200.0, 100.0]))
    statuses = [ctrl.step(np.zeros(3), _plant(np.zeros(3))).status for _ in range(5)]
    assert statuses[:4] == ["solver_failed"] * 4 and statuses[4] == "fault_solver"
    assert "simulator gone" in ctrl.state.reason
    nan_ctrl = oracle_controller(cfg, Overlay(1), 3, lambda th: np.full((2, 3), np.nan), LIMITS)
    nan_ctrl.set_goal(np.array([200.0, 100.0]))
    out = nan_ctrl.step(np.zeros(3), _plant(np.zeros(3)))
    assert out.status == "solver_failed" and np.all(out.dtheta == 0)


def test_yip_wiggles_first_then_converges_with_noise():
    cfg = yip_config_from(paper_config(3, STEP))
    ctrl = YipCamarilloController(cfg, Overlay(1), 3, LIMITS)
    ctrl.set_goal(P0 + A @ np.array([0.25, 0.15, -0.1]))
    assert ctrl.step(np.zeros(3), _plant(np.zeros(3))).status == "probing"
    ctrl.reset()
    k, _ = _run(
        ctrl, P0 + A @ np.array([0.25, 0.15, -0.1]), rng=np.random.default_rng(0), noise=0.3
    )
    assert k is not None and k < 400
    assert np.linalg.norm(ctrl.state.J - A) < 0.5 * np.linalg.norm(A)


def test_yip_respects_joint_limits():
    cfg = yip_config_from(paper_config(3, STEP))
    tight = (np.full(3, -0.05), np.full(3, 0.05))
    ctrl = YipCamarilloController(cfg, Overlay(1), 3, tight)
    ctrl.set_goal(P0 + A @ np.array([0.9, 0.9, 0.9]))  # far outside the limits
    theta = np.zeros(3)
    for _ in range(300):
        out = ctrl.step(theta, _plant(theta))
        theta = theta + out.dtheta
        assert np.all(theta <= 0.05 + 1e-12) and np.all(theta >= -0.05 - 1e-12)


def test_min_effort_step_solves_joints_in_mixed_units():
    # a step of a battery run (cm3, shape goal): radius px per m of tendon beside a roll in
    # rad; solved in joint units DAQP hit its iteration limit here and, step after step, the
    # controller faulted (16 of 20 runs)
    J = np.array([[-3.9997e5, -2.1945e3, 1.1035e3]])
    w = np.array([5e-5, 5e-5, 0.02])
    dx = np.array([-15.0])
    R, c = min_effort_problem(J, dx, w, 1e4)
    assert constrained_step(R, c, -w, w).status == "optimal"  # its step-bound-units retry
    res = min_effort_step(J, dx, w, 1e4, -w, w)
    assert res.status == "optimal"
    assert np.all(np.abs(res.dtheta) <= w * (1 + 1e-9))
    cost = lambda x: np.sum((R @ x + c) ** 2)  # noqa: E731
    rng = np.random.default_rng(0)
    others = rng.uniform(-w, w, size=(2000, 3))
    assert cost(res.dtheta) <= min(cost(x) for x in others) + 1e-9


@settings(deadline=None, max_examples=30)
@given(
    st.lists(st.floats(-500, 500), min_size=2, max_size=2),
    st.floats(0.1, 2.0),
    st.floats(1.0, 30.0),
)
def test_task_step_is_proportional_and_saturated(e, kp, s_max):
    dx = task_step(np.array(e), kp, s_max)
    assert np.linalg.norm(dx) <= s_max + 1e-9
    if kp * np.linalg.norm(e) <= s_max:
        np.testing.assert_allclose(dx, -kp * np.array(e))
    elif np.linalg.norm(e) > 0:  # same direction as −e
        assert np.dot(dx, -np.array(e)) > 0


def test_min_effort_problem_is_the_weighted_objective():
    rng = np.random.default_rng(3)
    J, dx, w = rng.normal(size=(2, 3)), rng.normal(size=2), np.array([0.01, 0.02, 0.5])
    R, c = min_effort_problem(J, dx, w, 1e4)
    x = rng.normal(size=3)
    direct = np.sum((x / w) ** 2) + 1e4 * np.sum((J @ x - dx) ** 2)
    assert np.sum((R @ x + c) ** 2) == pytest.approx(direct)


def test_yip_config_needs_a_step_bound():
    from app.control.config import ControllerConfig

    with pytest.raises(ValueError, match="step bound"):
        yip_config_from(ControllerConfig())
