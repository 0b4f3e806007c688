"""The fitted curves of a shape goal, for drawing over the image (GUI, snapshot).

The paper draws the constant-curvature arc it fits to the three body points; an S-shape goal
has one arc per segment (points 1-3 and 3-5), a mixed goal the arc of its curvature points.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.control.features import Curvature
from app.control.shape_features import arc_through, circle_through

_SIGNED = Curvature(signed=True)

#: Goal kinds with fitted arcs, and the point triples (indices into the goal's points).
_TRIPLES: dict[str, tuple[tuple[int, int, int], ...]] = {
    "radius": ((0, 1, 2),),
    "curvature": ((0, 1, 2),),
    "s_shape": ((0, 1, 2), (2, 3, 4)),
    "mixed": ((1, 2, 3),),  # [tip, c1, c2, c3]
}


def fitted_arcs(kind: str, points: np.ndarray, n: int = 24) -> list[dict[str, Any]]:
    """Arcs through the goal's points: ``[{"points": [[u, v], ...], "radius_px", "signed_radius_px"}]``.

    Args:
        kind: the goal kind (others give ``[]``).
        points: the goal's points ``(M, 2)`` px, in the goal's order (NaN rows: no arc).
        n: vertices per arc.

    Returns:
        One dict per fitted segment; radii are None for a straight segment.
    """
    p = np.asarray(points, dtype=float)
    out = []
    for tri in _TRIPLES.get(kind, ()):
        if p.ndim != 2 or p.shape[1] != 2 or max(tri) >= len(p):
            return []
        q = p[list(tri)]
        if not np.isfinite(q).all():
            continue
        fit = circle_through(q)
        kappa = float(_SIGNED(q).gamma[0])
        straight = fit is None or kappa == 0.0 or not math.isfinite(1.0 / kappa)
        out.append(
            {
                "points": arc_through(q, n).round(2).tolist(),
                "radius_px": None if straight else float(fit[1]),
                "signed_radius_px": None if straight else 1.0 / kappa,
            }
        )
    return out
