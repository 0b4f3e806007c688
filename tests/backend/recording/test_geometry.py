"""The fitted curvature circle of shape mode: exact on points of a known circle."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.backend.rerun_log.geometry import circle_polyline, circumcircle, shape_points


@settings(deadline=None, max_examples=200)
@given(
    cu=st.floats(-500, 500),
    cv=st.floats(-500, 500),
    r=st.floats(5, 3000),
    a=st.lists(st.floats(0, 2 * np.pi), min_size=3, max_size=3, unique=True),
)
def test_recovers_the_circle_through_three_points(cu, cv, r, a):
    angles = np.sort(np.asarray(a))
    gaps = np.diff(np.r_[angles, angles[0] + 2 * np.pi])
    if gaps.min() < 0.2:  # nearly coincident points: ill-conditioned, skip
        return
    pts = np.c_[cu + r * np.cos(angles), cv + r * np.sin(angles)]
    c = circumcircle(*pts)
    assert c is not None
    assert np.allclose(c.center, [cu, cv], atol=1e-6 * r + 1e-6)
    assert abs(c.radius - r) <= 1e-6 * r + 1e-6
    ring = circle_polyline(c)
    assert np.allclose(np.hypot(*(ring - c.center).T), c.radius)


def test_collinear_and_invalid_points_have_no_circle():
    assert circumcircle([0, 0], [1, 1], [2, 2]) is None
    assert circumcircle([0, 0], [0, 0], [5, 1]) is None
    assert circumcircle([0, 0], [np.nan, 1], [5, 1]) is None


def test_shape_points_picks_first_middle_last():
    pts = np.arange(10.0).reshape(5, 2)
    assert np.array_equal(shape_points(pts), pts[[0, 2, 4]])
    assert np.array_equal(shape_points(pts[:3]), pts[:3])
