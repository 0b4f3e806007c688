"""Shape features beyond the paper: S-shape signed curvatures and stacked (mixed) goals,
analytic dΓ/dv against finite differences, C told from S, fitted arcs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.control.features import Curvature, Overlay
from app.control.shape_features import (
    KPX,
    Scaled,
    SShape,
    Stacked,
    arc_through,
    circle_through,
    mixed_feature,
)


def fd_jacobian(f, points, h=1e-5):
    v = points.reshape(-1)
    d = points.shape[1]
    cols = []
    for i in range(v.size):
        vp, vm = v.copy(), v.copy()
        vp[i] += h
        vm[i] -= h
        cols.append((f(vp.reshape(-1, d)).gamma - f(vm.reshape(-1, d)).gamma) / (2 * h))
    return np.stack(cols, axis=1)


def arc(center, r, a0, a1, n=3):
    a = np.linspace(a0, a1, n)
    return np.stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a)], axis=1)


def s_curve(r1, r2, turn1, turn2):
    """Five points: a segment of radius r1 turning by turn1, then one of r2 turning by turn2
    (signed turns; opposite signs make an S), tangent-continuous at the middle point."""
    pts, heading, p = [np.zeros(2)], 0.0, np.zeros(2)
    for r, turn in ((r1, turn1), (r2, turn2)):
        for _ in range(2):
            dphi = turn / 2
            chord = 2 * r * math.sin(abs(dphi) / 2)
            heading += dphi / 2
            p = p + chord * np.array([math.cos(heading), math.sin(heading)])
            heading += dphi / 2
            pts.append(p)
    return np.array(pts)


def test_c_and_s_shapes_are_told_apart():
    c_shape = SShape()(s_curve(200.0, 150.0, 0.6, 0.5)).gamma
    s_shape = SShape()(s_curve(200.0, 150.0, 0.6, -0.5)).gamma
    assert np.sign(c_shape[0]) == np.sign(c_shape[1])
    assert np.sign(s_shape[0]) == -np.sign(s_shape[1])
    # each is KPX / radius in magnitude: 1/kpx
    np.testing.assert_allclose(np.abs(c_shape), KPX / np.array([200.0, 150.0]), rtol=1e-9)
    np.testing.assert_allclose(np.abs(s_shape), KPX / np.array([200.0, 150.0]), rtol=1e-9)
    # the unsigned curvature of the paper cannot tell them apart
    unsigned = Curvature()
    for shape in (s_curve(200.0, 150.0, 0.6, 0.5), s_curve(200.0, 150.0, 0.6, -0.5)):
        assert unsigned(shape[2:5]).gamma[0] == pytest.approx(1 / 150.0, rel=1e-9)


def test_sign_matches_the_signed_curvature_convention():
    # clockwise on screen (u right, v down): positive
    p = arc((0.0, 0.0), 100.0, 0.0, 1.2, n=5)  # counter-clockwise in a y-up frame = cw on screen
    g = SShape()(p).gamma
    k = Curvature(signed=True)(p[:3]).gamma[0]
    assert g[0] == pytest.approx(KPX * k)
    assert g[0] > 0 and g[1] > 0


finite = st.floats(-500.0, 500.0, allow_nan=False)


@settings(deadline=None, max_examples=150)
@given(st.lists(st.tuples(finite, finite), min_size=5, max_size=5))
def test_s_shape_jacobian_matches_finite_differences(pts):
    p = np.array(pts, dtype=float)
    sides = np.linalg.norm(np.diff(p, axis=0), axis=1)
    chords = (np.linalg.norm(p[2] - p[0]), np.linalg.norm(p[4] - p[2]))
    if min(sides) < 5.0 or min(chords) < 5.0:
        return
    fv = SShape()(p)
    num = fd_jacobian(SShape(), p)
    scale = np.abs(num).max() + 1e-12
    np.testing.assert_allclose(fv.jacobian, num, atol=1e-5 * scale + 1e-9)
    assert np.isfinite(fv.gamma).all()


@settings(deadline=None, max_examples=100)
@given(st.lists(st.tuples(finite, finite), min_size=4, max_size=4))
def test_mixed_jacobian_matches_finite_differences(pts):
    p = np.array(pts, dtype=float)
    c = p[1:]
    if min(np.linalg.norm(c[i] - c[j]) for i, j in ((0, 1), (1, 2), (0, 2))) < 5.0:
        return
    a, b = c[0] - c[1], c[1] - c[2]
    if abs(a[0] * b[1] - a[1] * b[0]) < 0.05 * np.linalg.norm(a) * np.linalg.norm(b):
        return  # |κ| has a kink at straight (a subgradient there, not the central difference)
    f = mixed_feature()
    fv = f(p)
    assert fv.gamma.shape == (3,) and fv.jacobian.shape == (3, 8)
    np.testing.assert_array_equal(fv.gamma[:2], p[0])
    assert fv.gamma[2] == pytest.approx(KPX * Curvature()(c).gamma[0])
    num = fd_jacobian(f, p)
    np.testing.assert_allclose(fv.jacobian, num, atol=1e-5 * (np.abs(num).max() + 1e-12) + 1e-9)


def test_a_point_read_by_two_parts_gets_both_derivatives():
    # the tip is overlaid (rows 0-1) and is also the curvature's last point (row 2)
    p = np.array([[30.0, 5.0], [0.0, 0.0], [15.0, 3.0]])
    kappa = Scaled(Curvature(), KPX)
    shared = Stacked(parts=((Overlay(1), (0,)), (kappa, (1, 2, 0))), num_points=3)
    fv = shared(p)
    np.testing.assert_allclose(fv.jacobian, fd_jacobian(shared, p), atol=1e-6)
    np.testing.assert_array_equal(fv.jacobian[:2, :2], np.eye(2))
    np.testing.assert_allclose(fv.jacobian[2, :2], kappa(p[[1, 2, 0]]).jacobian[0, 4:6])


def test_degenerate_points_are_finite_and_flagged():
    straight = np.stack([np.linspace(0, 100, 5), np.zeros(5)], axis=1)
    fv = SShape()(straight)
    assert np.isfinite(fv.gamma).all() and np.isfinite(fv.jacobian).all()
    np.testing.assert_allclose(fv.gamma, 0.0)
    assert fv.degenerate
    same = np.zeros((5, 2))
    fv = SShape()(same)
    assert fv.degenerate and np.isfinite(fv.gamma).all()


def test_bad_shapes_and_parts_are_refused():
    with pytest.raises(ValueError, match=r"\(5, 2\)"):
        SShape()(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="scale"):
        SShape(scale=0.0)
    with pytest.raises(ValueError, match="indices"):
        Stacked(parts=((Overlay(1), (3,)),), num_points=2)
    with pytest.raises(ValueError, match="point dimensions"):
        Stacked(parts=((Overlay(1), (0,)), (Overlay(1, point_dim=3), (0,))), num_points=1)


def test_overlay_of_3d_points():
    f = Overlay(num_points=2, point_dim=3)
    p = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    fv = f(p)
    assert f.dim == 6
    np.testing.assert_array_equal(fv.gamma, p.ravel())
    np.testing.assert_array_equal(fv.jacobian, np.eye(6))
    with pytest.raises(ValueError):
        f(p[:, :2])
    with pytest.raises(ValueError, match="point_dim"):
        Overlay(point_dim=4)


def test_fitted_arc_passes_through_its_points():
    p = arc((50.0, -20.0), 80.0, 0.3, 2.0)
    centre, radius = circle_through(p)
    np.testing.assert_allclose(centre, [50.0, -20.0], atol=1e-9)
    assert radius == pytest.approx(80.0)
    line = arc_through(p, n=41)
    np.testing.assert_allclose(line[0], p[0], atol=1e-9)
    np.testing.assert_allclose(line[-1], p[2], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(line - centre, axis=1), 80.0)
    assert np.min(np.linalg.norm(line - p[1], axis=1)) < 80.0 * 1.7 / 40  # passes the middle
    # the other way round (clockwise) and collinear points
    back = arc_through(p[::-1], n=41)
    assert np.min(np.linalg.norm(back - p[1], axis=1)) < 80.0 * 1.7 / 40
    flat = arc_through(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), n=3)
    np.testing.assert_allclose(flat, [[0, 0], [1, 0], [2, 0]])
    assert arc_through(np.full((3, 2), np.nan)).shape == (0, 2)
