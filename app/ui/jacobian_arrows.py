"""The learned Ĵ drawn at the tip: one arrow per joint, where a step of that joint moves it.

Column ``j`` of the tip's rows of Ĵ (px per rad or m) times the joint's step bound is the
tip's predicted image motion for one full step of joint ``j``; it is drawn
:data:`ARROW_STEPS` steps long so that it can be seen. While Ĵ is learnt the arrows swing
into place; near a contact singularity they collapse (a joint that no longer moves the tip
has a short arrow).
"""

from __future__ import annotations

import numpy as np

from app.backend.engine.snapshot import EngineSnapshot

#: Steps of each joint an arrow stands for (2 s of full steps at 15 Hz).
ARROW_STEPS = 30
#: Longest arrow drawn, px (camera): a wild Ĵ during probing stays on the image.
MAX_ARROW_PX = 120.0

Arrow = tuple[tuple[float, float], tuple[float, float]]
"""From the tip to where ``ARROW_STEPS`` steps of one joint would move it, camera px."""


def tip_rows(kind: str) -> slice | None:
    """Rows of Ĵ that are the tip's (u, v) for a goal kind, or None."""
    return slice(0, 2) if kind in ("target", "mixed") else None


def jacobian_arrows(snap: EngineSnapshot, tip_px: np.ndarray | None = None) -> tuple[Arrow, ...]:
    """One arrow per joint from the newest record's Ĵ, at ``tip_px`` (the tip drawn on the
    frame shown; None: the record's tip); () when there is none."""
    rec, goal = snap.latest, snap.goal
    tip = snap.roles.get("tip", ())
    if rec is None or goal is None or rec.jacobian is None or not len(tip) or snap.point_dim != 2:
        return ()
    rows = tip_rows(goal.kind)
    jac = np.asarray(rec.jacobian, dtype=float)
    pts = np.asarray(rec.points, dtype=float)
    if rows is None or jac.ndim != 2 or jac.shape[0] < 2 or pts.ndim != 2 or tip[0] >= len(pts):
        return ()
    base = pts[tip[0]] if tip_px is None else np.asarray(tip_px, dtype=float)
    step = snap.controller_config.step_max or (0.01,) * jac.shape[1]
    if not np.all(np.isfinite(base)) or len(step) != jac.shape[1]:
        return ()
    out = []
    for j in range(jac.shape[1]):
        d = jac[rows, j] * float(step[j]) * ARROW_STEPS
        if not np.all(np.isfinite(d)):
            d = np.zeros(2)
        length = float(np.hypot(*d))
        if length > MAX_ARROW_PX:
            d = d * (MAX_ARROW_PX / length)
        out.append(
            ((float(base[0]), float(base[1])), (float(base[0] + d[0]), float(base[1] + d[1])))
        )
    return tuple(out)
