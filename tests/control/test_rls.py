"""RLS estimate of Ĵ: exact on a linear plant, averages noise where Broyden copies it,
forgets a changed plant, keeps its covariance bounded, and guards bad input."""

from __future__ import annotations

import numpy as np
import pytest

from app.control.config import ControllerConfig
from app.control.estimator import broyden_update
from app.control.rls import rls_update

SCALE = np.array([0.01, 0.01, 0.02])


def _steps(rng: np.random.Generator, k: int) -> np.ndarray:
    return rng.choice([-1.0, 1.0], size=(k, 3)) * SCALE


def test_a_linear_plant_is_identified_and_the_prior_forgotten():
    rng = np.random.default_rng(0)
    J_true = rng.normal(0, 200, (2, 3))
    J, P = np.ones((2, 3)), np.eye(3)
    for dth in _steps(rng, 100):
        upd, P = rls_update(J, P, dth, J_true @ dth, SCALE, 0.9)
        assert upd.applied
        J = upd.J
    assert np.allclose(J, J_true, rtol=1e-3, atol=1e-2)


def test_noise_is_averaged_where_broyden_copies_it():
    """A tip pressed into an obstacle: true gains of a few px/rad, 0.2 px noise per step."""
    rng = np.random.default_rng(1)
    J_true = np.array([[5.0, -3.0, 1.0], [2.0, 4.0, -1.0]])
    J_rls, P, J_b = J_true.copy(), np.eye(3), J_true.copy()
    err_rls, err_b = [], []
    for dth in _steps(rng, 300):
        dg = J_true @ dth + rng.normal(0, 0.2, 2)
        upd, P = rls_update(J_rls, P, dth, dg, SCALE, 0.9)
        J_rls = upd.J
        J_b = broyden_update(J_b, dth, dg, 0.7).J
        err_rls.append(np.linalg.norm(J_rls - J_true))
        err_b.append(np.linalg.norm(J_b - J_true))
    assert np.median(err_rls[50:]) < 0.8 * np.median(err_b[50:])


def test_a_changed_plant_is_learned_within_a_few_memories():
    rng = np.random.default_rng(2)
    J_free, J_contact = rng.normal(0, 200, (2, 3)), rng.normal(0, 20, (2, 3))
    J, P = np.ones((2, 3)), np.eye(3)
    for plant, k in ((J_free, 40), (J_contact, 80)):
        for dth in _steps(rng, k):
            upd, P = rls_update(J, P, dth, plant @ dth, SCALE, 0.9)
            J = upd.J
    assert np.allclose(J, J_contact, rtol=1e-3, atol=0.5)


def test_the_covariance_stays_bounded_when_one_direction_is_never_excited():
    J, P = np.ones((2, 3)), np.eye(3)
    dth = np.array([0.01, 0.0, 0.0])
    for _ in range(500):  # forgetting alone would grow P's unexcited block as 0.9^-k
        upd, P = rls_update(J, P, dth, np.array([1.0, 2.0]), SCALE, 0.9)
        J = upd.J
    assert np.isfinite(P).all() and np.trace(P) <= 3.0 + 1e-9
    assert np.allclose(P, P.T)


@pytest.mark.parametrize(
    ("dth", "dg", "reason"),
    [
        (np.array([np.nan, 0.0, 0.0]), np.array([1.0, 1.0]), "non_finite_input"),
        (np.array([0.01, 0.0, 0.0]), np.array([np.inf, 1.0]), "non_finite_input"),
        (np.zeros(3), np.array([1.0, 1.0]), "tiny_step"),
    ],
)
def test_bad_or_tiny_input_changes_nothing(dth, dg, reason):
    J, P = np.ones((2, 3)), np.eye(3)
    upd, P2 = rls_update(J, P, dth, dg, SCALE, 0.9, min_step=1e-6)
    assert not upd.applied and upd.reason == reason
    assert upd.J is J and P2 is P


def test_the_config_names_its_needs():
    with pytest.raises(ValueError, match="step_max"):
        ControllerConfig(estimator="rls")
    with pytest.raises(ValueError, match="rls_forgetting"):
        ControllerConfig(estimator="rls", step_max=(0.01,), rls_forgetting=0.0)
    with pytest.raises(ValueError, match="estimator"):
        ControllerConfig(estimator="kalman")  # type: ignore[arg-type]
