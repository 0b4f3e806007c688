"""Low-pass filter (exact discrete form of the paper's ODE) and the metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from app.control.filters import LowPass
from app.control.metrics import ede, prediction_residual, ymm


@settings(deadline=None, max_examples=100)
@given(rate=st.floats(0.1, 50.0), dt=st.floats(1e-3, 0.5), k=st.integers(1, 60))
def test_low_pass_matches_the_ode_for_a_step_input(rate, dt, k):
    # dx_f/dt = -Λ (x_f - x) with x constant: x_f(t) = x + (x_f(0) - x) exp(-Λ t)
    f = LowPass(rate, dt)
    x0, x = np.array([1.0, -2.0]), np.array([5.0, 3.0])
    f(x0)
    for _ in range(k):
        y = f(x)
    assert np.allclose(y, x + (x0 - x) * math.exp(-rate * k * dt), rtol=1e-10, atol=1e-12)


def test_low_pass_first_sample_reset_and_gain_change():
    f = LowPass(2.0, 1 / 15)
    assert f.value is None
    assert np.array_equal(f(np.array([3.0])), [3.0])  # no ramp from zero
    assert f.alpha == pytest.approx(1 - math.exp(-2 / 15))
    f.set_gain(math.inf, 1 / 15)  # Λ = inf: no filtering, the state is kept
    assert np.array_equal(f(np.array([7.0])), [7.0])
    f.reset()
    assert f.value is None
    with pytest.raises(ValueError):
        LowPass(0.0, 0.1)


def test_ymm_is_sqrt_det_and_zero_when_tall():
    rng = np.random.default_rng(0)
    for _ in range(20):
        J = rng.normal(size=(2, 3)) * 100
        assert ymm(J) == pytest.approx(math.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)
    assert ymm(np.ones((2, 3))) == pytest.approx(0.0, abs=1e-12)  # rank 1
    assert ymm(np.ones((6, 4))) == 0.0
    assert math.isnan(ymm(np.full((2, 3), np.nan)))


@settings(deadline=None, max_examples=50)
@given(arrays(float, (4,), elements=st.floats(-1e3, 1e3)))
def test_ede_and_residual(e):
    assert ede(e) == pytest.approx(np.linalg.norm(e))
    J = np.arange(8.0).reshape(4, 2)
    dtheta = np.array([0.5, -1.0])
    assert prediction_residual(e, J, dtheta) == pytest.approx(np.linalg.norm(e - J @ dtheta))
