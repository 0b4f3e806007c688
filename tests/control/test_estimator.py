"""Broyden update (Theorem 1 as properties), its guards, and the initialisations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from app.control.config import J0Config
from app.control.estimator import broyden_update, initial_jacobian

dims = st.tuples(st.integers(1, 6), st.integers(1, 6))
elems = st.floats(-100, 100, allow_nan=False)


@st.composite
def problems(draw):
    N, n = draw(dims)
    J = draw(arrays(float, (N, n), elements=elems))
    dtheta = draw(arrays(float, (n,), elements=st.floats(-1, 1)))
    dgamma = draw(arrays(float, (N,), elements=elems))
    seed = draw(st.integers(0, 2**31))
    return J, dtheta, dgamma, seed


@settings(deadline=None, max_examples=200)
@given(problems())
def test_beta_one_satisfies_the_secant_condition(p):
    J, dtheta, dgamma, _ = p
    if dtheta @ dtheta < 1e-6:
        return
    upd = broyden_update(J, dtheta, dgamma, 1.0)
    assert upd.applied and upd.reason == "applied"
    assert np.allclose(upd.J @ dtheta, dgamma, atol=1e-9 * (1 + np.abs(dgamma).max()))


@settings(deadline=None, max_examples=200)
@given(problems())
def test_broyden_is_the_smallest_frobenius_change_among_secant_matrices(p):
    J, dtheta, dgamma, seed = p
    if dtheta @ dtheta < 1e-6:
        return
    J1 = broyden_update(J, dtheta, dgamma, 1.0).J
    best = np.linalg.norm(J1 - J)
    rng = np.random.default_rng(seed)
    N, n = J.shape
    # every secant matrix is J1 + Z (I - P), P the projector onto dtheta
    P = np.outer(dtheta, dtheta) / (dtheta @ dtheta)
    for _ in range(50):
        Z = rng.normal(size=(N, n)) * rng.choice([1e-3, 1.0, 100.0])
        other = J1 + Z @ (np.eye(n) - P)
        assert np.allclose(other @ dtheta, dgamma, atol=1e-6 * (1 + np.abs(dgamma).max()))
        assert np.linalg.norm(other - J) >= best * (1 - 1e-12)


@settings(deadline=None, max_examples=100)
@given(problems(), st.floats(0.0, 1.0))
def test_beta_scales_the_change(p, beta):
    J, dtheta, dgamma, _ = p
    if dtheta @ dtheta < 1e-6:
        return
    full = broyden_update(J, dtheta, dgamma, 1.0).J - J
    part = broyden_update(J, dtheta, dgamma, beta).J - J
    assert np.allclose(part, beta * full, atol=1e-9 * (1 + np.abs(full).max()))


def test_tiny_step_is_not_applied():
    J = np.ones((2, 3))
    upd = broyden_update(J, np.full(3, 1e-14), np.ones(2), 0.7, min_step=1e-12)
    assert not upd.applied and upd.reason == "tiny_step" and upd.J is J


@pytest.mark.parametrize("bad", ["dtheta", "dgamma"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_input_is_not_applied(bad, value):
    J = np.ones((2, 3))
    dtheta, dgamma = np.full(3, 0.1), np.ones(2)
    (dtheta if bad == "dtheta" else dgamma)[0] = value
    upd = broyden_update(J, dtheta, dgamma, 0.7)
    assert not upd.applied and upd.reason == "non_finite_input"
    assert np.array_equal(upd.J, np.ones((2, 3)))


def test_overflowing_result_keeps_the_previous_jacobian():
    J = np.zeros((2, 3))
    with np.errstate(over="ignore", invalid="ignore"):  # numpy warns about the overflow
        dtheta, dgamma = np.array([1e-160, 0.0, 0.0]), np.array([1e150, 0.0])
        upd = broyden_update(J, dtheta, dgamma, 1.0, min_step=1e-200)
    assert not upd.applied and upd.reason == "non_finite_result"
    assert np.isfinite(upd.J).all()


def test_informativeness_gate_and_innovation_rejection():
    J = np.eye(2, 3) * 10.0
    scale = np.full(3, 0.1)
    small = np.array([0.001, 0.0, 0.0])  # 1 % of the step bound
    gated = broyden_update(J, small, np.zeros(2), 0.7, gate=0.05, step_scale=scale)
    assert gated.reason == "not_informative" and not gated.applied
    big = broyden_update(J, np.array([0.01, 0, 0]), np.array([50.0, 0]), 0.7, reject_ratio=2.0)
    assert big.reason == "inconsistent" and not big.applied
    assert big.residual == pytest.approx(49.9)
    fine = broyden_update(J, np.array([0.01, 0, 0]), np.array([0.15, 0]), 0.7, reject_ratio=2.0)
    assert fine.applied and fine.residual == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("cfg", "expected"),
    [
        (J0Config(), np.ones((2, 3))),
        (J0Config(mode="scaled", scale=100.0), np.full((2, 3), 100.0)),
        (J0Config(mode="identity", scale=2.0), 2.0 * np.eye(2, 3)),
        (J0Config(mode="matrix", matrix=((1, 2, 3), (4, 5, 6))), np.arange(1.0, 7).reshape(2, 3)),
        (J0Config(mode="probe", scale=10.0), np.full((2, 3), 10.0)),
    ],
)
def test_initial_jacobian(cfg, expected):
    assert np.array_equal(initial_jacobian(cfg, 2, 3), expected)


def test_bad_initialisations_are_clear_errors():
    with pytest.raises(ValueError, match="shape"):
        initial_jacobian(J0Config(mode="matrix", matrix=((1.0, 2.0),)), 2, 3)
    with pytest.raises(ValueError, match="mode"):
        J0Config(mode="random")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="non-zero"):
        J0Config(scale=0.0)
    with pytest.raises(ValueError, match="matrix"):
        J0Config(mode="matrix")
