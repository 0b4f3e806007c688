r"""Keeping a redundant input away from its joint limits (a least-squares margin term).

A local image-space step is blind to the joint limits until it hits them: on the cm3 a
learned Ĵ that overrates roll runs roll to its limit while the bend crosses the straight
pose, and the tip then cannot get round. Inside a margin of its range each input adds one
row to the step's least squares,

.. math::

    \min_{Δθ}\ \|Ĵ Δθ + e\|^2 + μ \sum_{i \in \mathcal{M}}
        \Big(\frac{θ_{ref,i} + Δθ_i - c_i}{m\,h_i}\Big)^2 ,

with h_i the half range, c_i the margin's inner edge on the side of θ_ref,i, m the margin as a
fraction of h_i and μ (px²) the weight at the limit itself: the term is 0 inside the inner
part of the range and μ at the limit, so it trades against μ px² of feature error there. It
uses the joint limits only (an actuator fact), no kinematic model.

Armed on a stall (``limit_margin_on_stall``), the same term is an escape: a stall with an
input within one step bound of its limit means the local optimum sits on that limit, where
the other inputs may be unable to finish the move (the EndoWrist pressed on a rigid plane
with its pitch at the limit: its yaw and roll columns turn parallel); from then on the step
keeps the input out of the margin and the re-probed Ĵ finds another way.
"""

from __future__ import annotations

import numpy as np


def limit_margin_rows(
    theta_ref: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray],
    margin: float,
    weight_px2: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows ``(R (k, n), r (k,))`` added to ``min ‖ĴΔθ + e‖²`` as ``‖RΔθ + r‖²``, one per
    input inside the margin; None when none is (or the term is off: margin or weight <= 0).

    Args:
        theta_ref: the reference the step adds to, ``(n,)`` joint units.
        limits: absolute joint limits ``(lower, upper)``, each ``(n,)``.
        margin: m in (0, 1], the margin as a fraction of the half range.
        weight_px2: μ, the term's weight at the limit, px².
    """
    if margin <= 0.0 or weight_px2 <= 0.0:
        return None
    lo, hi = limits
    half = (hi - lo) / 2.0
    finite = np.isfinite(half) & (half > 0.0)
    if not finite.any():
        return None
    mid = np.where(finite, (lo + hi) / 2.0, 0.0)
    width = np.where(finite, margin * half, 1.0)
    u = np.where(finite, (theta_ref - mid) / np.where(finite, half, 1.0), 0.0)
    inside = finite & (np.abs(u) > 1.0 - margin)
    if not inside.any():
        return None
    idx = np.flatnonzero(inside)
    edge = mid[idx] + np.sign(u[idx]) * (1.0 - margin) * half[idx]
    scale = np.sqrt(weight_px2) / width[idx]
    R = np.zeros((idx.size, theta_ref.size))
    R[np.arange(idx.size), idx] = scale
    return R, scale * (theta_ref[idx] - edge)


def at_limit(
    theta_ref: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray],
    step_lb: np.ndarray,
    step_ub: np.ndarray,
) -> np.ndarray:
    """``(n,) bool``: the inputs within one step (bounds ``step_lb < 0 < step_ub``, ``(n,)``,
    joint units) of a limit at ``theta_ref``: a step towards it is cut short by the limit.
    An unbounded step counts only at the limit itself."""
    lo, hi = limits
    up = np.where(np.isfinite(step_ub), np.maximum(step_ub, 0.0), 0.0)
    down = np.where(np.isfinite(step_lb), np.maximum(-step_lb, 0.0), 0.0)
    near: np.ndarray = (theta_ref >= hi - up) | (theta_ref <= lo + down)
    return near
