"""Feature functions: curvature on circles, analytic dΓ/dv against finite differences,
degenerate inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.control.features import Curvature, Overlay, RadiusOfCurvature, feature_error

finite = st.floats(-1e3, 1e3, allow_nan=False)


def circle_points(r, center, phase, spread, rotation):
    """Three points on a circle of radius r, at angles phase + (0, s1, s1 + s2), rotated."""
    angles = phase + np.array([0.0, spread[0], spread[0] + spread[1]])
    p = np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)
    c, s = math.cos(rotation), math.sin(rotation)
    return p @ np.array([[c, -s], [s, c]]).T + np.asarray(center)


def fd_jacobian(f, points, h=1e-5):
    v = points.reshape(-1)
    cols = []
    for i in range(v.size):
        vp, vm = v.copy(), v.copy()
        vp[i] += h
        vm[i] -= h
        cols.append((f(vp.reshape(-1, 2)).gamma - f(vm.reshape(-1, 2)).gamma) / (2 * h))
    return np.stack(cols, axis=1)


@settings(deadline=None, max_examples=200)
@given(
    r=st.floats(5.0, 5e3),
    cx=finite,
    cy=finite,
    phase=st.floats(0, 2 * math.pi),
    s1=st.floats(0.3, 2.5),
    s2=st.floats(0.3, 2.5),
    rotation=st.floats(0, 2 * math.pi),
)
def test_curvature_of_points_on_a_circle_is_one_over_r(r, cx, cy, phase, s1, s2, rotation):
    p = circle_points(r, (cx, cy), phase, (s1, s2), rotation)
    k = Curvature()(p)
    assert k.gamma[0] == pytest.approx(1.0 / r, rel=1e-7)
    assert not k.degenerate
    radius = RadiusOfCurvature(max_radius_px=1e6)(p)
    assert radius.gamma[0] == pytest.approx(r, rel=1e-7)
    # the signed curvature flips with the order of the points
    signed = Curvature(signed=True)
    assert signed(p).gamma[0] == pytest.approx(-signed(p[::-1]).gamma[0], rel=1e-9)
    assert abs(signed(p).gamma[0]) == pytest.approx(1.0 / r, rel=1e-7)


def test_signed_curvature_sign_convention():
    # v1 -> v2 -> v3 turning clockwise on screen (v down): positive
    p = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    assert Curvature(signed=True)(p).gamma[0] > 0
    assert Curvature(signed=True)(p[::-1]).gamma[0] < 0


@settings(deadline=None, max_examples=150)
@given(
    r=st.floats(20.0, 2e3),
    cx=st.floats(0, 640),
    cy=st.floats(0, 480),
    phase=st.floats(0, 2 * math.pi),
    s1=st.floats(0.4, 2.0),
    s2=st.floats(0.4, 2.0),
    signed=st.booleans(),
)
def test_curvature_jacobian_matches_finite_differences(r, cx, cy, phase, s1, s2, signed):
    p = circle_points(r, (cx, cy), phase, (s1, s2), 0.0)
    f = Curvature(signed=signed)
    fv = f(p)
    assert fv.jacobian.shape == (1, 6)
    scale = 1.0 / r**2  # dκ/dv is O(κ / r)
    assert np.allclose(fv.jacobian, fd_jacobian(f, p, h=1e-4 * r), atol=1e-5 * scale, rtol=1e-5)


@settings(deadline=None, max_examples=150)
@given(
    r=st.floats(20.0, 2e3),
    cx=st.floats(0, 640),
    cy=st.floats(0, 480),
    phase=st.floats(0, 2 * math.pi),
    s1=st.floats(0.4, 2.0),
    s2=st.floats(0.4, 2.0),
)
def test_radius_jacobian_matches_finite_differences(r, cx, cy, phase, s1, s2):
    p = circle_points(r, (cx, cy), phase, (s1, s2), 0.0)
    f = RadiusOfCurvature(max_radius_px=1e7)
    fv = f(p)
    assert np.allclose(fv.jacobian, fd_jacobian(f, p, h=1e-4 * r), atol=1e-5, rtol=1e-5)


@settings(deadline=None, max_examples=50)
@given(m=st.integers(1, 5), data=st.data())
def test_overlay_is_the_stacked_points_with_identity_jacobian(m, data):
    p = np.array(data.draw(st.lists(st.tuples(finite, finite), min_size=m, max_size=m)))
    f = Overlay(num_points=m)
    fv = f(p)
    assert f.dim == 2 * m and f.num_points == m
    assert np.array_equal(fv.gamma, p.reshape(-1))
    assert np.allclose(fv.jacobian, fd_jacobian(f, p, h=0.5), atol=1e-12)
    assert not fv.degenerate
    fv.gamma[0] += 1.0  # Γ is a copy
    assert f(p).gamma[0] == p[0, 0]


@pytest.mark.parametrize(
    "points",
    [
        [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],  # collinear
        [[0.0, 0.0], [3.0, 0.0], [1.0, 0.0]],  # collinear, middle point outside
        [[5.0, 5.0], [5.0, 5.0], [9.0, 1.0]],  # coincident pair
        [[5.0, 5.0], [5.0, 5.0], [5.0, 5.0]],  # all coincident
    ],
)
def test_degenerate_points_give_a_finite_value_and_a_flag(points):
    p = np.array(points)
    for f in (Curvature(), Curvature(signed=True), RadiusOfCurvature()):
        fv = f(p)
        assert fv.degenerate
        assert np.isfinite(fv.gamma).all() and np.isfinite(fv.jacobian).all()
    assert Curvature()(p).gamma[0] == 0.0
    assert RadiusOfCurvature(max_radius_px=1e4)(p).gamma[0] == 1e4


def test_nearly_straight_radius_is_capped_and_flagged():
    p = np.array([[0.0, 0.0], [100.0, 0.01], [200.0, 0.0]])  # true radius ~ 5e5 px
    fv = RadiusOfCurvature(max_radius_px=1e4)(p)
    assert fv.gamma[0] == 1e4 and fv.degenerate
    assert not np.any(fv.jacobian)


def test_wrong_point_count_is_a_clear_error():
    with pytest.raises(ValueError, match=r"\(3, 2\)"):
        Curvature()(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="num_points"):
        Overlay(num_points=0)


def test_feature_error_sign():
    assert np.array_equal(feature_error(np.array([3.0]), np.array([1.0])), [2.0])
