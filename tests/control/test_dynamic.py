"""Moving targets: Piepmeier's dynamic Broyden update and the feed-forward DD-PMI step, on a
known linear plant (lockstep)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from app.control import DDPMIController, Overlay, broyden_update, paper_config, robust_config
from app.control.dynamic import DynamicConfig, DynamicDDPMIController, dynamic_broyden_update

A = np.array([[180.0, -60.0, 90.0], [40.0, 170.0, -70.0]])  # px per rad
P0 = np.array([320.0, 240.0])
STEP = (0.05, 0.05, 0.05)
LIMITS = (np.full(3, -1.0), np.full(3, 1.0))

vec = st.floats(-100.0, 100.0, allow_nan=False)


@settings(deadline=None, max_examples=200)
@given(
    J=arrays(float, (2, 3), elements=vec),
    dtheta=arrays(float, (3,), elements=st.floats(-1.0, 1.0)),
    dgamma=arrays(float, (2,), elements=vec),
    dgoal=arrays(float, (2,), elements=vec),
    beta=st.floats(0.0, 1.0),
)
def test_dynamic_update_is_the_static_one_on_the_feature_change(J, dtheta, dgamma, dgoal, beta):
    """Δe − ∂e/∂t·Δt = ΔΓ: with the known goal motion both updates agree."""
    de = dgamma - dgoal  # e = Γ − Γd
    dyn = dynamic_broyden_update(J, dtheta, de, -dgoal, beta)
    sta = broyden_update(J, dtheta, dgamma, beta)
    assert dyn.applied == sta.applied and dyn.reason == sta.reason
    np.testing.assert_allclose(dyn.J, sta.J, rtol=1e-9, atol=1e-9 * (1 + np.abs(sta.J).max()))


def test_a_static_update_on_the_error_learns_the_target_motion():
    """Static Broyden fed Δe (target moving at 3 px/step) is biased; the dynamic one is not."""
    rng = np.random.default_rng(0)
    J_static = J_dynamic = np.ones((2, 3))
    drift = np.array([3.0, -2.0])  # ΔΓd per step, px
    for _ in range(400):
        dtheta = rng.normal(0.0, 0.05, 3)
        de = A @ dtheta - drift
        J_static = broyden_update(J_static, dtheta, de, 1.0).J
        J_dynamic = dynamic_broyden_update(J_dynamic, dtheta, de, -drift, 1.0).J
    assert np.linalg.norm(J_dynamic - A) < 1e-6 * np.linalg.norm(A)
    assert np.linalg.norm(J_static - A) > 0.2 * np.linalg.norm(A)


def _closed_loop(ctrl, goal_at, rate_at, steps, *, dynamic: bool, theta0=None):
    """Lockstep linear plant; returns the raw tracking errors ‖Γ(t) − Γd(t)‖ px."""
    theta = np.zeros(3) if theta0 is None else theta0.copy()
    errors = []
    for k in range(steps):
        t = k * ctrl.config.period_s
        gd = goal_at(t)
        if dynamic:
            ctrl.set_goal_motion(gd, rate_at(t))
        else:
            ctrl.set_goal(gd)
        points = (P0 + A @ theta).reshape(1, 2)
        errors.append(float(np.linalg.norm(points[0] - gd)))
        out = ctrl.step(theta, points)
        theta = np.clip(theta + out.dtheta, *LIMITS)
    return np.array(errors)


def _circle(radius=40.0, period=12.0, center=(330.0, 250.0)):
    w = 2 * math.pi / period

    def goal(t):
        return np.array(
            [center[0] + radius * math.cos(w * t), center[1] + radius * math.sin(w * t)]
        )

    def rate(t):
        return radius * w * np.array([-math.sin(w * t), math.cos(w * t)])

    return goal, rate


def test_without_goal_motion_it_is_the_static_controller_exactly():
    cfg = robust_config(3, STEP)
    a = DDPMIController(cfg, Overlay(), 3, LIMITS)
    b = DynamicDDPMIController(cfg, Overlay(), 3, LIMITS)
    theta = np.zeros(3)
    rng = np.random.default_rng(3)
    for k in range(120):
        goal = np.array([300.0, 200.0]) if k < 60 else np.array([350.0, 260.0])
        a.set_goal(goal)
        b.set_goal(goal)
        pts = (P0 + A @ theta + rng.normal(0, 0.3, 2)).reshape(1, 2)
        oa, ob = a.step(theta, pts), b.step(theta, pts)
        np.testing.assert_array_equal(oa.dtheta, ob.dtheta)
        assert oa.status == ob.status
        np.testing.assert_array_equal(a.jacobian, b.jacobian)
        theta = np.clip(theta + oa.dtheta, *LIMITS)


@pytest.mark.parametrize("preset", [paper_config, robust_config])
def test_feed_forward_tracks_a_circle_better_than_the_static_loop(preset):
    """One 40 px circle in 12 s (21 px/s, 1.4 px per period), after a 150-step approach."""
    goal, rate = _circle()
    cfg = preset(3, STEP)
    results = {}
    for dynamic in (False, True):
        # lockstep: the plant is where it was sent one period later, no extra lead needed
        ctrl = DynamicDDPMIController(cfg, Overlay(), 3, LIMITS, dynamic=DynamicConfig(lead_s=0.0))
        start = goal(0.0)
        ctrl.set_goal(start)
        theta = np.zeros(3)
        for _ in range(150):  # approach and learn Ĵ on the static start point
            pts = (P0 + A @ theta).reshape(1, 2)
            theta = np.clip(theta + ctrl.step(theta, pts).dtheta, *LIMITS)
        assert np.linalg.norm(P0 + A @ theta - start) < 2.0
        err = _closed_loop(ctrl, goal, rate, 180, dynamic=dynamic, theta0=theta)
        results[dynamic] = (math.sqrt(np.mean(err**2)), err.max())
    rms_static, max_static = results[False]
    rms_dynamic, max_dynamic = results[True]
    assert rms_dynamic < 0.1 * rms_static, results  # measured: 0.06 vs 8.5 px
    assert max_dynamic < 1.5, results  # px, with 1.4 px of target motion per period


def test_goal_motion_is_validated_and_can_be_cleared():
    ctrl = DynamicDDPMIController(
        paper_config(3, STEP), Overlay(), 3, LIMITS, dynamic=DynamicConfig(lead_s=0.0)
    )
    with pytest.raises(ValueError, match="gamma_d_rate"):
        ctrl.set_goal_motion(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="gamma_d_rate"):
        ctrl.set_goal_motion(np.zeros(2), np.array([np.nan, 0.0]))
    ctrl.set_goal_motion(np.array([320.0, 240.0]), np.array([1.0, 0.0]))
    assert ctrl.moving
    # a moving goal is never "converged", even when the error is zero now
    out = ctrl.step(np.zeros(3), P0.reshape(1, 2))
    assert out.status != "converged"
    ctrl.clear_motion()
    assert not ctrl.moving
    assert ctrl.step(np.zeros(3), P0.reshape(1, 2)).status == "converged"
    with pytest.raises(ValueError, match="lead_s"):
        DynamicConfig(lead_s=-1.0)
