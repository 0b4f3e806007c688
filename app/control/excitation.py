r"""Persistent excitation: a small step along the direction Ĵ has learned least about.

A bounded step often stays at one corner of the step box for many periods (every input at
its Δθmax), so every secant has the same direction and least squares learns Ĵ along that
direction only: a combination of inputs that always moved together (the cm3's two cables
and its roll) stays whatever the last probe said. The step then trusts a column it has
never checked, and can stall against a joint limit or the cable coupling while the
unchecked inputs would have reached the goal.

The RLS covariance P (of the step-box-normalised input z = Δθ / Δθmax) says which
direction that is: its eigenvector :math:`u` of the largest eigenvalue. When P is
ill-conditioned (:math:`λ_{max} / λ_{min} >` ``ratio``) the step gets

.. math:: Δθ ← Δθ + s\, a\, \lVert z_{qp} \rVert_\infty\, \mathrm{diag}(Δθ_{max})\, u

(``a`` the fraction of the box, proportional to the step so that it vanishes near the
goal), clipped to the step box. The sign :math:`s` alternates from one excited step to
the next: a constant offset would only make a new constant direction (nothing more
learned), while ±x varies the secants and adds nothing on average. When one sign breaks a
row of :math:`G Δθ \le h` or is clipped away the other is tried, and when neither fits
the step is left as it is.
"""

from __future__ import annotations

import numpy as np


def least_excited(P: np.ndarray, ratio: float) -> np.ndarray | None:
    """Unit eigenvector of P's largest eigenvalue, or None when λmax/λmin <= ``ratio``."""
    w, U = np.linalg.eigh(0.5 * (P + P.T))
    if not np.all(np.isfinite(w)) or w[-1] <= ratio * max(float(w[0]), 1e-12):
        return None
    return np.asarray(U[:, -1], dtype=float)


def excite(
    dtheta: np.ndarray,
    *,
    P: np.ndarray,
    scale: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    fraction: float,
    ratio: float,
    sign: float = 1.0,
) -> tuple[np.ndarray, float]:
    """The QP's step ``dtheta`` plus the excitation of the module docstring.

    Args:
        dtheta: the constrained least-squares step, ``(n,)`` joint units.
        P: RLS covariance of the normalised input, ``(n, n)``.
        scale: Δθmax per joint, ``(n,)`` (> 0).
        lb, ub: the step box of this period (limits included), ``(n,)``.
        G, h: the inequality rows ``G Δθ <= h`` (None: none).
        fraction: a, the excitation as a fraction of the step box (0: off).
        ratio: condition number of P above which the step is excited.
        sign: the sign this step tries first (the caller alternates it).

    Returns:
        ``(Δθ, s)``: the step and the sign used (0 when it was not excited).
    """
    if fraction <= 0.0:
        return dtheta, 0.0
    u = least_excited(P, ratio)
    size = float(np.max(np.abs(dtheta / scale))) if dtheta.size else 0.0
    if u is None or size <= 0.0:
        return dtheta, 0.0
    x = fraction * size * scale * u
    for s in (sign, -sign):
        cand = np.clip(dtheta + s * x, lb, ub)
        moved = float(np.max(np.abs((cand - dtheta) / scale))) > 0.25 * fraction * size
        if moved and (G is None or h is None or bool(np.all(G @ cand <= h + 1e-12))):
            return np.asarray(cand, dtype=float), s
    return dtheta, 0.0
