"""move_jp trajectories: synchronised rest-to-rest trapezoids within velocity/acceleration limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.backend.crtk.simulated.trajectory import Trajectory, psm_limits

V, A = psm_limits(8)
deltas = st.lists(st.floats(-1.0, 1.0), min_size=8, max_size=8)


def test_a_short_yaw_move_is_a_triangle_of_the_dvrk_acceleration() -> None:
    start, goal = np.zeros(8), np.zeros(8)
    goal[0] = math.radians(10.0)
    t = Trajectory(start, goal, V, A, t0=5.0)
    assert t.duration == pytest.approx(2 * math.sqrt(goal[0] / A[0]))  # 0.667 s at 90 deg/s^2
    q, v = t.at(5.0 + t.duration / 2)
    assert q[0] == pytest.approx(goal[0] / 2) and v[0] == pytest.approx(A[0] * t.duration / 2)


@settings(deadline=None, max_examples=60)
@given(deltas, st.floats(0.05, 1.0))
def test_limits_hold_and_every_joint_arrives_together(delta: list[float], ratio: float) -> None:
    start = np.linspace(-0.2, 0.2, 8)
    goal = start + np.array(delta)
    t = Trajectory(start, goal, V * ratio, A * ratio, t0=0.0, min_duration_s=0.01)
    times = np.linspace(0.0, t.duration, 401)
    q = np.array([t.at(x)[0] for x in times])
    v = np.array([t.at(x)[1] for x in times])
    assert np.all(np.abs(v) <= V * ratio * (1 + 1e-9) + 1e-12)
    acc = np.diff(v, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(acc) <= A * ratio * (1 + 1e-6) + 1e-9)
    assert np.allclose(q[0], start) and np.allclose(q[-1], goal)
    assert np.allclose(v[0], 0.0) and np.allclose(v[-1], 0.0, atol=1e-9)
    moving = np.abs(goal - start) > 1e-9
    s = (q[:, moving] - start[moving]) / (goal - start)[moving]  # one shared progress
    assert np.allclose(s, s[:, :1], atol=1e-9)
    assert t.done(t.duration) and not t.done(t.duration * 0.99)


def test_a_move_to_the_current_position_lasts_the_minimum() -> None:
    t = Trajectory(np.ones(8), np.ones(8), V, A, t0=1.0, min_duration_s=0.01)
    assert t.duration == 0.01 and not t.done(1.005) and t.done(1.01)
    assert np.allclose(t.at(1.005)[0], 1.0)
