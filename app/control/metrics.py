"""Scalar measures of the loop: EDE, Yoshikawa manipulability, Broyden prediction residual."""

from __future__ import annotations

import math

import numpy as np


def ede(e: np.ndarray) -> float:
    """Euclidean distance error ‖e‖₂ (px for the overlay feature).

    Args:
        e: the error Γ − Γd, shape ``(N,)``.
    """
    return math.sqrt(float(np.dot(e, e)))


def ymm(J: np.ndarray) -> float:
    r"""Yoshikawa manipulability :math:`Φ = \sqrt{\det(Ĵ Ĵ^T)}` of an ``(N, n)`` Jacobian.

    Computed as the product of the singular values, which equals the square root of the
    determinant for N <= n and never takes the root of a negative rounding error. For
    N > n, Ĵ Ĵᵀ is singular and Φ = 0. Non-finite Ĵ gives NaN.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] > J.shape[1]:
        return 0.0
    if not np.isfinite(J).all():
        return math.nan
    return float(np.prod(np.linalg.svd(J, compute_uv=False)))


def prediction_residual(dgamma: np.ndarray, J: np.ndarray, dtheta: np.ndarray) -> float:
    """‖ΔΓ − Ĵ Δθ‖₂: how far the (pre-update) estimate mispredicted the measured change.

    Args:
        dgamma: measured ΔΓ, ``(N,)``.
        J: Ĵ, ``(N, n)``.
        dtheta: measured Δθ, ``(n,)``.
    """
    r = dgamma - J @ dtheta
    return math.sqrt(float(np.dot(r, r)))
