"""Constraints: joint limits as step bounds, feature-space rows, image rectangles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.control.constraints import (
    KeepInRect,
    LinearFeatureConstraint,
    LinearInequality,
    NoGoRect,
    stack,
    step_bounds,
)
from app.control.step import constrained_step


@settings(deadline=None, max_examples=200)
@given(
    ref=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    box=st.lists(st.floats(0.01, 0.5), min_size=3, max_size=3),
)
def test_step_bounds_never_let_the_command_leave_the_limits(ref, box):
    ref, box = np.array(ref), np.array(box)
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)
    b = step_bounds(ref, -box, box, (lower, upper))
    assert (b.lb <= 0).all() and (b.ub >= 0).all()  # Δθ = 0 always allowed
    assert (b.lb >= -box).all() and (b.ub <= box).all()
    for x in (b.lb, b.ub):
        cmd = ref + x
        inside = (ref >= lower) & (ref <= upper)
        # from inside, the command stays inside; from outside it never goes further out
        assert np.all(~inside | ((cmd >= lower - 1e-12) & (cmd <= upper + 1e-12)))
        assert np.all(inside | (np.abs(cmd) <= np.abs(ref) + 1e-12))


def test_step_bounds_examples():
    b = step_bounds(
        np.array([0.95, -0.95, 0.0]),
        -np.full(3, 0.1),
        np.full(3, 0.1),
        (np.full(3, -1.0), np.full(3, 1.0)),
    )
    assert np.allclose(b.lb, [-0.1, -0.05, -0.1]) and np.allclose(b.ub, [0.05, 0.1, 0.1])
    beyond = step_bounds(
        np.array([1.5]), np.array([-0.1]), np.array([0.1]), (np.array([-1.0]), np.array([1.0]))
    )
    assert beyond.lb[0] == -0.1 and beyond.ub[0] == 0.0


def test_linear_feature_constraint_rows():
    C, d = np.array([[1.0, 0.0], [0.0, -1.0]]), np.array([100.0, -50.0])
    gamma, J = np.array([90.0, 60.0]), np.array([[2.0, 0.0, 1.0], [0.0, 3.0, 0.0]])
    ineq = LinearFeatureConstraint(C, d).inequality(gamma, J)
    assert np.allclose(ineq.G, C @ J)
    assert np.allclose(ineq.h, d - C @ gamma)  # [10, 10]
    violated = LinearFeatureConstraint(C, d).inequality(np.array([120.0, 60.0]), J)
    assert violated.h[0] == 0.0  # relaxed: no worse than now
    strict = LinearFeatureConstraint(C, d, relax=False).inequality(np.array([120.0, 60.0]), J)
    assert strict.h[0] == -20.0
    with pytest.raises(ValueError, match="finite"):
        LinearFeatureConstraint(np.array([[np.nan, 0.0]]), np.array([1.0]))


def test_keep_in_rect_holds_for_the_linear_prediction():
    J = np.array([[50.0, 0.0], [0.0, 50.0]])
    gamma = np.array([95.0, 50.0])
    e = gamma - np.array([115.0, 50.0])  # the goal pulls u to 115, outside
    rows = KeepInRect((0.0, 0.0, 100.0, 100.0), margin_px=2.0).inequality(gamma, J)
    res = constrained_step(J, e, -np.ones(2), np.ones(2), rows.G, rows.h)
    predicted = gamma + J @ res.dtheta
    assert predicted[0] == pytest.approx(98.0, abs=1e-6)


@pytest.mark.parametrize(
    ("point", "side_value"),
    [
        ((-10.0, 50.0), ("u", "<=", 0.0)),  # left of the rectangle
        ((50.0, 130.0), ("v", ">=", 100.0)),  # below
        ((-5.0, -30.0), ("v", "<=", 0.0)),  # corner region: the farther side wins
        ((95.0, 50.0), ("u", ">=", 100.0)),  # inside, nearest side is the right one
    ],
)
def test_no_go_rect_uses_the_nearest_side(point, side_value):
    gamma = np.array(point)
    ineq = NoGoRect((0.0, 0.0, 100.0, 100.0)).inequality(gamma, np.eye(2))
    axis, op, value = side_value
    k = 0 if axis == "u" else 1
    sign = 1.0 if op == "<=" else -1.0
    assert np.allclose(ineq.G, sign * np.eye(2)[k])
    if op == "<=":
        assert ineq.h[0] == pytest.approx(max(value - gamma[k], 0.0))
    else:
        assert ineq.h[0] == pytest.approx(max(gamma[k] - value, 0.0))


def test_no_go_rect_blocks_a_straight_path_through_it():
    J = np.eye(2) * 100.0
    gamma = np.array([-20.0, 50.0])  # left of the box, goal on the other side
    e = gamma - np.array([150.0, 50.0])
    rows = NoGoRect((0.0, 0.0, 100.0, 100.0), margin_px=5.0).inequality(gamma, J)
    res = constrained_step(J, e, -np.ones(2), np.ones(2), rows.G, rows.h)
    assert (gamma + J @ res.dtheta)[0] <= -5.0 + 1e-6


def test_rect_validation_and_point_index():
    with pytest.raises(ValueError, match="min < max"):
        KeepInRect((10.0, 0.0, 5.0, 100.0))
    with pytest.raises(ValueError, match="overlay"):
        NoGoRect((0.0, 0.0, 1.0, 1.0), point=1).inequality(np.zeros(2), np.eye(2))


def test_stack():
    a = LinearInequality(np.ones((1, 2)), np.ones(1))
    b = LinearInequality(np.zeros((0, 2)), np.zeros(0))
    assert stack([]) is None and stack([b]) is None
    assert stack([a, b]) is a
    both = stack([a, a])
    assert both.G.shape == (2, 2) and both.h.shape == (2,)
