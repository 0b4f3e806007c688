"""A path being drawn in the GUI: clicked points, time-stamped at a chosen speed (pure logic).

Successive clicks in the *path* click mode add vertices; their times follow from the
polyline's arc length at the chosen speed, ``t_k = Σ_{j<k} ‖p_{j+1} − p_j‖ / speed`` (the
path's samples are joined linearly, :class:`app.backend.goals.paths.TargetPath`), so the target
moves at a constant speed along the drawing. A loaded file keeps its own times; clicks after
a load extend it at the chosen speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.backend.goals.paths import PathError, TargetPath

#: Allowed drawing speed, px/s (the engine follows a few px/s well; see docs/goals.md, "Moving targets").
SPEED_RANGE_PX_S = (0.5, 100.0)
#: Most vertices of one drawn path.
MAX_PATH_POINTS = 200
#: Two clicks closer than this (px) are one vertex (a double click, a jittery hand).
MIN_SPACING_PX = 0.5


def check_speed(speed: object) -> float:
    """The drawing speed as a float, px/s.

    Raises:
        ValueError: not a finite number in :data:`SPEED_RANGE_PX_S`.
    """
    try:
        x = float(speed)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"the path speed must be a number, got {speed!r}") from None
    lo, hi = SPEED_RANGE_PX_S
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"the path speed must be in [{lo:g}, {hi:g}] px/s, got {speed!r}")
    return x


def timed(points: np.ndarray, speed: float, t0: float = 0.0) -> np.ndarray:
    """Times ``(K,)`` s of the vertices ``(K, D)`` travelled at ``speed`` from ``t0``."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return t0 + np.concatenate([[0.0], np.cumsum(steps)]) / speed


@dataclasses.dataclass
class PathDraft:
    """Vertices of a path not sent yet; times are given (a loaded file) or by the speed."""

    points: list[tuple[float, ...]] = dataclasses.field(default_factory=list)
    """Vertices, px (or mm for a loaded sensor path), in order."""
    file_times: list[float] | None = None
    """Times of the loaded file's vertices, s (None: the draft is timed by the speed)."""
    units: str = "px"
    """``px`` (drawn or loaded) or ``mm`` (a loaded 3-D sensor path)."""

    def __len__(self) -> int:
        return len(self.points)

    def clear(self) -> None:
        """Forget the draft."""
        self.points.clear()
        self.file_times = None
        self.units = "px"

    def add(self, u: float, v: float) -> str:
        """Append a clicked vertex; returns what the operator is told.

        Raises:
            ValueError: the draft is full or holds a 3-D (mm) path.
        """
        if self.units != "px":
            raise ValueError("the draft is a 3-D (mm) path from a file: clear it to draw")
        if len(self.points) >= MAX_PATH_POINTS:
            raise ValueError(f"at most {MAX_PATH_POINTS} path points: send or clear the path")
        if self.points and math.dist(self.points[-1], (u, v)) < MIN_SPACING_PX:
            return "Same point as the previous one: not added."
        self.points.append((float(u), float(v)))
        n = len(self.points)
        more = "click the next point" if n == 1 else "click more, or Send path"
        return f"Path point {n} at ({u:.1f}, {v:.1f}) px: {more}."

    def load(self, path: TargetPath) -> None:
        """Replace the draft by a loaded path (its own times)."""
        self.points = [tuple(float(x) for x in p) for p in path.points]
        self.file_times = [float(t) for t in path.times]
        self.units = path.units

    def times(self, speed: float) -> np.ndarray:
        """Vertex times ``(K,)`` s: the file's, extended (or all) at ``speed`` px/s."""
        p = np.asarray(self.points, dtype=float).reshape(len(self.points), -1)
        known = [] if self.file_times is None else self.file_times[: len(p)]
        if not known:
            return timed(p, speed)
        rest = timed(p[len(known) - 1 :], speed, known[-1])[1:]
        return np.concatenate([known, rest])

    def rows(self, speed: object) -> tuple[tuple[float, ...], ...]:
        """``((t_s, u, v), ...)`` for ``SetPath`` (``(t_s, x, y, z)`` for a mm path).

        Raises:
            ValueError: fewer than two vertices, or a bad speed.
        """
        if len(self.points) < 2:
            raise ValueError(
                "a path needs at least two points: choose the path click mode and click the"
                " image (or load a path file)"
            )
        t = self.times(check_speed(speed))
        return tuple((float(ti), *p) for ti, p in zip(t, self.points, strict=True))

    def target_path(self, speed: object) -> TargetPath:
        """The draft as a :class:`TargetPath` (for saving).

        Raises:
            ValueError: as :meth:`rows`; PathError for an invalid path.
        """
        rows = self.rows(speed)
        return TargetPath([r[0] for r in rows], [r[1:] for r in rows], self.units)

    def summary(self, speed: object, *, drawable: bool = True) -> str:
        """One line about the draft: vertices, length, duration (``drawable``: image clicks
        can add vertices)."""
        n = len(self.points)
        if n == 0 and not drawable:
            return "No path: load a path file (t_s, x, y, z in mm)."
        if n == 0:
            return "No path drawn: choose the **path** click mode and click the image."
        if n == 1:
            return "1 point: click the next one."
        unit = self.units
        p = np.asarray(self.points, dtype=float)
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        try:
            duration = f"{self.times(check_speed(speed))[-1]:.1f} s"
        except (ValueError, PathError):
            duration = "? s (bad speed)"
        src = "from a file" if self.file_times is not None else "drawn"
        return f"{n} points {src}, {length:.0f} {unit} long, {duration}."
