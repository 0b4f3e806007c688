r"""Online estimate of the combined Jacobian Ĵ (paper: Broyden update, Theorem 1).

.. math::

    Ĵ_{k+1} = Ĵ_k + β\,\frac{(ΔΓ - Ĵ_k Δθ)\,Δθ^T}{Δθ^T Δθ},\qquad 0 \le β \le 1

With β = 1, Ĵ_{k+1} Δθ = ΔΓ (the secant condition) and the change is the smallest in
Frobenius norm among all matrices that satisfy it; β scales that change.

Guards (each returns the old Ĵ with ``applied=False`` and a reason): non-finite input,
‖Δθ‖ below ``min_step``, the optional informativeness gate ‖Δθ/Δθmax‖ < ``gate``, the
optional innovation rejection ‖ΔΓ‖ > ``reject_ratio``·‖Ĵ‖₂‖Δθ‖, and a non-finite result
(the previous Ĵ is kept: the NaN guard).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from app.control.config import J0Config

#: reasons for which the motion should keep accumulating rather than be discarded
ACCUMULATE_REASONS = frozenset({"tiny_step", "not_informative"})


class JacobianUpdate(NamedTuple):
    """Result of one Broyden update."""

    J: np.ndarray
    """The new Ĵ ``(N, n)`` (the old one, unchanged, when not applied)."""
    applied: bool
    """True when Ĵ changed."""
    reason: str
    """``applied``, ``tiny_step``, ``not_informative``, ``non_finite_input``,
    ``inconsistent`` or ``non_finite_result``."""
    residual: float = math.nan
    """Prediction residual ‖ΔΓ − Ĵ_old Δθ‖ (NaN when it was not computed)."""


def broyden_update(
    J: np.ndarray,
    dtheta: np.ndarray,
    dgamma: np.ndarray,
    beta: float,
    *,
    min_step: float = 1e-12,
    gate: float = 0.0,
    step_scale: np.ndarray | None = None,
    reject_ratio: float = 0.0,
) -> JacobianUpdate:
    """One guarded Broyden update of Ĵ.

    Args:
        J: current Ĵ, ``(N, n)``, px per joint unit.
        dtheta: measured Δθ, ``(n,)`` joint units.
        dgamma: measured ΔΓ, ``(N,)``.
        beta: β in [0, 1].
        min_step: no update when ‖Δθ‖ < this (joint units).
        gate: no update when ‖Δθ / step_scale‖ < gate (0: off).
        step_scale: Δθmax per joint for the gate, ``(n,)``.
        reject_ratio: reject when ‖ΔΓ‖ > ratio·‖Ĵ‖₂‖Δθ‖ (0: off).

    Returns:
        :class:`JacobianUpdate`; never raises on numeric input of the right shapes.
    """
    ss = float(np.dot(dtheta, dtheta))
    if not math.isfinite(ss):
        return JacobianUpdate(J, False, "non_finite_input")
    if ss < min_step * min_step:
        return JacobianUpdate(J, False, "tiny_step")
    if gate > 0.0 and step_scale is not None:
        g = dtheta / step_scale
        if float(np.dot(g, g)) < gate * gate:
            return JacobianUpdate(J, False, "not_informative")
    r = dgamma - np.dot(J, dtheta)
    rr = float(np.dot(r, r))
    if not math.isfinite(rr):  # a non-finite ΔΓ (Ĵ is always finite)
        return JacobianUpdate(J, False, "non_finite_input")
    residual = math.sqrt(rr)
    if reject_ratio > 0.0:
        bound = reject_ratio * float(np.linalg.norm(J, 2)) * math.sqrt(ss)
        if math.sqrt(float(np.dot(dgamma, dgamma))) > bound:
            return JacobianUpdate(J, False, "inconsistent", residual)
    J_new = J + r[:, None] * ((beta / ss) * dtheta)
    if not math.isfinite(J_new.sum()):
        return JacobianUpdate(J, False, "non_finite_result", residual)
    return JacobianUpdate(J_new, True, "applied", residual)


def initial_jacobian(cfg: J0Config, N: int, n: int) -> np.ndarray:
    """Ĵ(0) for a :class:`J0Config`, ``(N, n)``.

    ``ones``/``scaled``: scale·ones; ``identity``: scale·eye(N, n); ``matrix``: scale·matrix;
    ``probe``: scale·ones, the prior kept for any column probing cannot measure.

    Raises:
        ValueError: when ``matrix`` does not have shape ``(N, n)``.
    """
    if cfg.mode == "identity":
        return cfg.scale * np.eye(N, n)
    if cfg.mode == "matrix":
        m = np.array(cfg.matrix, dtype=float)
        if m.shape != (N, n):
            raise ValueError(f"J0 matrix has shape {m.shape}, the controller needs {(N, n)}")
        return cfg.scale * m
    return np.full((N, n), float(cfg.scale))
