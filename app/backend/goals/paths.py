"""Target paths for trajectory following: the file format, sampling, and the tracking error.

A path is a goal that moves: positions over time, px in the image (or mm in a 3-D sensor's
frame), linear between samples. Two file formats, told apart by the suffix:

* CSV (``.csv``): a header naming the columns, then one sample per line; ``#`` starts a
  comment line::

      # a 20 s circle
      t_s,u,v
      0.0,180.0,110.0
      0.25,179.9,111.6

  (``t_s,x,y,z`` for a 3-D sensor path in mm).
* JSON (``.json``): ``{"units": "px", "points": [[t_s, u, v], ...]}`` (units ``px`` or
  ``mm``; 3 numbers per point for px, 4 for mm).

Times are seconds from the start of the path, strictly increasing, the first >= 0 (it is
shifted to 0). Errors name the file and the line or point.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class PathError(ValueError):
    """A path that cannot be used (malformed file, times not increasing, not finite)."""


class PathSample(NamedTuple):
    """The goal at one instant."""

    position: np.ndarray
    """Γd(t), ``(D,)`` px (or mm)."""
    velocity: np.ndarray
    """Γ̇d(t), ``(D,)`` px/s (or mm/s); zero after the end."""
    done: bool
    """t is at or past the last sample."""


class TargetPath:
    """A piecewise-linear path ``Γd(t)`` through timed samples."""

    def __init__(
        self, times: Sequence[float], points: Sequence[Sequence[float]], units: str = "px"
    ):
        """Args:
        times: sample times ``(K,)`` s, strictly increasing, first >= 0 (shifted to 0).
        points: positions ``(K, D)``, D = 2 (px) or 3 (mm).
        units: ``"px"`` or ``"mm"``.

        Raises:
            PathError: fewer than two samples, bad shapes, non-finite values, times not
                strictly increasing, or units that do not match D.
        """
        t = np.asarray(times, dtype=float)
        p = np.asarray(points, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise PathError(f"a path needs at least two samples, got {t.size}")
        if p.ndim != 2 or p.shape[0] != t.size or p.shape[1] not in (2, 3):
            raise PathError(
                f"points must be (K, 2) px or (K, 3) mm for K = {t.size}, got {p.shape}"
            )
        if units not in ("px", "mm") or (units == "px") != (p.shape[1] == 2):
            raise PathError(f"units {units!r} do not fit {p.shape[1]}-D points (px: 2-D, mm: 3-D)")
        if not (np.isfinite(t).all() and np.isfinite(p).all()):
            bad = int(np.argmax(~(np.isfinite(t) & np.isfinite(p).all(axis=1))))
            raise PathError(f"sample {bad} is not finite: t={t[bad]!r}, {p[bad].tolist()}")
        if t[0] < 0.0:
            raise PathError(f"times must start at >= 0 s, got {t[0]:g}")
        steps = np.diff(t)
        if (steps <= 0.0).any():
            bad = int(np.argmax(steps <= 0.0)) + 1
            raise PathError(f"times must increase strictly: sample {bad} at {t[bad]:g} s")
        self.times = t - t[0]
        self.points = p.copy()
        self.units = units
        self._vel = np.diff(self.points, axis=0) / steps[:, None]

    @property
    def dim(self) -> int:
        """D: 2 (px) or 3 (mm)."""
        return int(self.points.shape[1])

    @property
    def duration_s(self) -> float:
        """Time of the last sample, s."""
        return float(self.times[-1])

    @property
    def start(self) -> np.ndarray:
        """The first position ``(D,)``."""
        return self.points[0].copy()

    @property
    def end(self) -> np.ndarray:
        """The last position ``(D,)``."""
        return self.points[-1].copy()

    def sample(self, t: float) -> PathSample:
        """Γd(t) and Γ̇d(t), linear between samples; the start before 0, the end after the last."""
        if not t > 0.0:
            return PathSample(self.start, self._vel[0].copy(), False)
        if t >= self.times[-1]:
            return PathSample(self.end, np.zeros(self.dim), True)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        pos = self.points[k] + self._vel[k] * (t - self.times[k])
        return PathSample(pos, self._vel[k].copy(), False)

    def outside(self, resolution: tuple[int, int]) -> int | None:
        """Index of the first px sample outside the ``(width, height)`` image, else None."""
        w, h = resolution
        u, v = self.points[:, 0], self.points[:, 1]
        bad = ~((u >= 0) & (u < w) & (v >= 0) & (v < h))
        return int(np.argmax(bad)) if bad.any() else None

    def as_rows(self) -> list[list[float]]:
        """``[[t_s, *position], ...]`` (JSON-friendly)."""
        return [[float(t), *map(float, p)] for t, p in zip(self.times, self.points, strict=True)]

    def peak_speed(self) -> float:
        """Largest segment speed, px/s (or mm/s)."""
        return float(np.linalg.norm(self._vel, axis=1).max())


def circle_path(
    center: Sequence[float],
    radius: float,
    period_s: float,
    *,
    turns: float = 1.0,
    samples_per_turn: int = 72,
    start_angle_rad: float = 0.0,
) -> TargetPath:
    """A circle in the image, ``u = cu + r cos φ``, ``v = cv + r sin φ``, φ = φ0 + 2πt/T.

    Args:
        center: ``(cu, cv)`` px.
        radius: r, px (> 0).
        period_s: T, s per turn (> 0).
        turns: number of turns (> 0).
        samples_per_turn: vertices per turn (>= 8).
        start_angle_rad: φ0, rad.

    Raises:
        PathError: on non-positive sizes.
    """
    if not (radius > 0 and period_s > 0 and turns > 0 and samples_per_turn >= 8):
        raise PathError("circle needs radius > 0, period_s > 0, turns > 0, samples_per_turn >= 8")
    k = max(2, int(math.ceil(turns * samples_per_turn)) + 1)
    t = np.linspace(0.0, turns * period_s, k)
    phi = start_angle_rad + 2.0 * math.pi * t / period_s
    pts = np.stack([center[0] + radius * np.cos(phi), center[1] + radius * np.sin(phi)], axis=1)
    return TargetPath(t, pts, "px")


def _rows_to_path(rows: list[list[float]], units: str, where: str) -> TargetPath:
    width = 3 if units == "px" else 4
    for i, r in enumerate(rows):
        if len(r) != width:
            raise PathError(f"{where}: point {i} needs {width} numbers (t_s and the position)")
    try:
        return TargetPath([r[0] for r in rows], [r[1:] for r in rows], units)
    except PathError as exc:
        raise PathError(f"{where}: {exc}") from None


def _parse_csv(text: str, where: str) -> TargetPath:
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    lines = [(i, ln) for i, ln in lines if ln and not ln.startswith("#")]
    if not lines:
        raise PathError(f"{where}: empty path file")
    header = [c.strip() for c in lines[0][1].split(",")]
    if header == ["t_s", "u", "v"]:
        units = "px"
    elif header == ["t_s", "x", "y", "z"]:
        units = "mm"
    else:
        raise PathError(f"{where}: line {lines[0][0]}: header must be t_s,u,v or t_s,x,y,z")
    rows = []
    for lineno, ln in lines[1:]:
        try:
            rows.append([float(x) for x in ln.split(",")])
        except ValueError:
            raise PathError(f"{where}: line {lineno}: not numbers: {ln!r}") from None
        if len(rows[-1]) != len(header):
            raise PathError(f"{where}: line {lineno}: {len(header)} columns expected")
    return _rows_to_path(rows, units, where)


def _parse_json(text: str, where: str) -> TargetPath:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PathError(f"{where}: not JSON: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("points"), list):
        raise PathError(f'{where}: expected {{"units": "px", "points": [[t_s, u, v], ...]}}')
    units = doc.get("units", "px")
    if units not in ("px", "mm"):
        raise PathError(f"{where}: units must be 'px' or 'mm', got {units!r}")
    rows = doc["points"]
    if not all(isinstance(r, list) and all(isinstance(x, int | float) for x in r) for r in rows):
        raise PathError(f"{where}: every point must be a list of numbers")
    return _rows_to_path([[float(x) for x in r] for r in rows], units, where)


def parse_path(text: str, fmt: str, where: str = "path") -> TargetPath:
    """Parse path text in ``fmt`` ``"csv"`` or ``"json"`` (``where`` names it in errors)."""
    if fmt == "csv":
        return _parse_csv(text, where)
    if fmt == "json":
        return _parse_json(text, where)
    raise PathError(f"{where}: unknown path format {fmt!r} (csv or json)")


def load_path(file: str | pathlib.Path) -> TargetPath:
    """Read a ``.csv`` or ``.json`` path file.

    Raises:
        PathError: unreadable, unknown suffix, or malformed (the message names the file).
    """
    p = pathlib.Path(file)
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in ("csv", "json"):
        raise PathError(f"{p}: path files end in .csv or .json")
    try:
        text = p.read_text()
    except OSError as exc:
        raise PathError(f"{p}: cannot read: {exc.strerror or exc}") from None
    return parse_path(text, fmt, str(p))


def save_path(path: TargetPath, file: str | pathlib.Path) -> None:
    """Write ``path`` as ``.csv`` or ``.json`` (by suffix)."""
    p = pathlib.Path(file)
    if p.suffix.lower() == ".json":
        p.write_text(json.dumps({"units": path.units, "points": path.as_rows()}))
        return
    header = "t_s,u,v" if path.units == "px" else "t_s,x,y,z"
    body = "\n".join(",".join(f"{x:.6g}" for x in r) for r in path.as_rows())
    p.write_text(f"{header}\n{body}\n")


class TrackingStats:
    """Running tracking error over a followed path: count, RMS and max (Γ units)."""

    def __init__(self) -> None:
        self.n = 0
        self._sum_sq = 0.0
        self.max = 0.0

    def add(self, error: float) -> None:
        """Add one error sample ‖tip − Γd(t)‖ (ignored when not finite)."""
        if math.isfinite(error):
            self.n += 1
            self._sum_sq += error * error
            self.max = max(self.max, error)

    @property
    def rms(self) -> float:
        """√(mean error²); NaN before the first sample."""
        return math.sqrt(self._sum_sq / self.n) if self.n else math.nan

    def as_dict(self) -> dict[str, float | int | None]:
        """``{"n", "rms", "max"}`` with None for undefined values."""
        return {
            "n": self.n,
            "rms": self.rms if self.n else None,
            "max": self.max if self.n else None,
        }
