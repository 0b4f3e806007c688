r"""Recursive least squares with forgetting for Ĵ: an alternative to the Broyden update.

Broyden fits the latest secant only; with noisy ΔΓ (a tip pressed into an obstacle moves
less than the pixel noise per step) each update copies that noise into Ĵ and the step
direction wanders. RLS fits every secant since the last reset, weighted by λ^age, so
noise averages out while a change of the plant (contact) is forgotten within ~1/(1 − λ)
steps. In the step-box-normalised input z = Δθ / Δθmax (joints of different units weigh
alike), with K = Ĵ diag(Δθmax):

.. math::

    g = \frac{P z}{λ + z^T P z},\qquad K ← K + (ΔΓ − K z)\,g^T,\qquad
    P ← (P − g\,z^T P) / λ

P starts at I (the first full step is a secant update, as Broyden's β = 1) and its trace
is capped at n (unexcited directions would otherwise grow without bound: wind-up).
"""

from __future__ import annotations

import math

import numpy as np

from app.control.estimator import JacobianUpdate


def rls_update(
    J: np.ndarray,
    P: np.ndarray,
    dtheta: np.ndarray,
    dgamma: np.ndarray,
    scale: np.ndarray,
    forgetting: float,
    *,
    min_step: float = 1e-12,
) -> tuple[JacobianUpdate, np.ndarray]:
    """One RLS update of Ĵ and its normalised covariance P.

    Args:
        J: current Ĵ, ``(N, n)``, Γ units per joint unit.
        P: covariance of the normalised input, ``(n, n)`` (symmetric, positive definite).
        dtheta: measured Δθ since the last update, ``(n,)`` joint units.
        dgamma: measured ΔΓ over the same interval, ``(N,)``.
        scale: Δθmax per joint, ``(n,)`` (> 0): the normalisation of z.
        forgetting: λ in (0, 1].
        min_step: no update while ‖Δθ‖ is below this, joint units (the motion accumulates).

    Returns:
        ``(update, P_new)``; the old Ĵ and P when no update was made.
    """
    ss = float(np.dot(dtheta, dtheta))
    if not math.isfinite(ss) or not np.isfinite(dgamma).all():
        return JacobianUpdate(J, False, "non_finite_input"), P
    if ss < min_step * min_step:
        return JacobianUpdate(J, False, "tiny_step"), P
    z = dtheta / scale
    K = J * scale
    r = dgamma - K @ z
    Pz = P @ z
    g = Pz / (forgetting + float(z @ Pz))
    K_new = K + np.outer(r, g)
    P_new = (P - np.outer(g, Pz)) / forgetting
    P_new = 0.5 * (P_new + P_new.T)
    n = P.shape[0]
    tr = float(np.trace(P_new))
    if tr > n:  # bounded covariance: no wind-up in directions the steps do not excite
        P_new *= n / tr
    J_new = K_new / scale
    if not (math.isfinite(J_new.sum()) and math.isfinite(tr)):
        return JacobianUpdate(J, False, "non_finite_result", math.sqrt(float(r @ r))), P
    return JacobianUpdate(J_new, True, "applied", math.sqrt(float(r @ r))), P_new
