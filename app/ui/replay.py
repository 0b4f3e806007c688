"""Replay of a recording inside the console: recorded camera, overlays and plots at a cursor.

:class:`ReplayData` turns a loaded recording (:func:`app.backend.recording.load_recording`)
into arrays indexed by row ``k`` of the per-step table; :class:`ReplayCursor` is the
play / pause / scrub state, advanced in session time (``t_s``) at a chosen speed. No robot
is involved: replay only shows what was recorded.
"""

from __future__ import annotations

import bisect
import dataclasses
import pathlib
from typing import Any

import cv2
import numpy as np

from app.backend.engine.telemetry import SessionEvent
from app.backend.goals.shape_fit import fitted_arcs
from app.backend.rerun_log.geometry import circumcircle, shape_points
from app.ui.overlay import OverlayData

#: Replay speeds offered (x real time).
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)


def _col(steps: Any, name: str, default: float = np.nan) -> np.ndarray:
    if name in steps.columns:
        return steps[name].to_numpy(dtype=np.float64, na_value=np.nan)
    return np.full(len(steps), default)


def decode_jpeg(data: bytes) -> np.ndarray:
    """JPEG bytes -> ``(H, W, 3) uint8`` RGB.

    Raises:
        ValueError: when the bytes are not a decodable image.
    """
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("a recorded camera frame could not be decoded")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


@dataclasses.dataclass
class ReplayData:
    """A recording as arrays over its ``T`` steps."""

    name: str
    """Recording folder name."""
    steps: np.ndarray
    """Control step of each row ``(T,) int``."""
    t: np.ndarray
    """Session time ``(T,)`` s, starting at 0."""
    ede: np.ndarray
    """EDE ``(T,)`` px."""
    ymm: np.ndarray
    """YMM ``(T,)``."""
    points: np.ndarray
    """Tracked points ``(T, M, 2)`` px (NaN where invalid)."""
    valid: np.ndarray
    """``(T, M) bool``."""
    gamma_d: np.ndarray
    """Goal ``(T, Nmax)`` (NaN-padded)."""
    goal_kind: list[str]
    """Goal kind per row."""
    phase: list[str]
    """Phase per row."""
    state: list[str]
    """Engine state per row."""
    tip: int
    """Index of the tip marker."""
    curvature: tuple[int, ...]
    """Indices of the three curvature points (empty: first, middle and last marker)."""
    frame_steps: list[int]
    """Steps that carry a camera frame, ascending."""
    frames: dict[int, bytes]
    """JPEG per step in :attr:`frame_steps`."""
    events: list[SessionEvent]
    """Recorded events, in order."""
    resolution: tuple[int, int]
    """``(W, H)`` of the recorded frames, px."""
    roles: dict[str, tuple[int, ...]] = dataclasses.field(default_factory=dict)
    """Marker roles of the session (``s_shape``, ``mixed`` ... -> point indices)."""

    @property
    def length(self) -> int:
        """``T``, the number of rows."""
        return len(self.steps)

    def frame_at(self, k: int) -> np.ndarray | None:
        """The newest recorded frame at or before row ``k`` (None before the first)."""
        i = bisect.bisect_right(self.frame_steps, int(self.steps[k])) - 1
        return None if i < 0 else decode_jpeg(self.frames[self.frame_steps[i]])

    def overlay_at(self, k: int, trace_len: int = 300) -> OverlayData:
        """Overlays of row ``k``: recorded points, goal, trace up to ``k``, fitted circle."""
        pts, valid = self.points[k], self.valid[k]
        kind = self.goal_kind[k]
        target = None
        if kind in ("target", "mixed") and np.all(np.isfinite(self.gamma_d[k, :2])):
            target = (float(self.gamma_d[k, 0]), float(self.gamma_d[k, 1]))
        lo = max(0, k + 1 - trace_len)
        trace = self.points[lo : k + 1, self.tip] if self.tip < self.points.shape[1] else None
        circle = cpts = None
        idx = list(self.curvature) or list(range(pts.shape[0]))
        if kind in ("radius", "curvature") and len(idx) >= 3 and np.all(valid[idx]):
            cpts = shape_points(pts[idx])
            circle = circumcircle(*cpts)
        arcs = self._arcs(kind, pts, valid)
        return OverlayData(
            points=pts,
            valid=valid,
            tip_index=self.tip,
            target=target,
            trace=trace,
            circle=circle,
            circle_points=cpts,
            arcs=arcs,
            caption=f"REPLAY  step {int(self.steps[k])}  t {self.t[k]:.1f} s",
        )

    def _arcs(self, kind: str, pts: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, ...]:
        """Fitted arcs of an S-shape or mixed goal at one row (as the live view draws them)."""
        idx = self.roles.get(kind, ())
        if kind == "mixed" and not idx:
            idx = (self.tip, *self.curvature)
        if kind not in ("s_shape", "mixed") or not idx or max(idx) >= len(pts):
            return ()
        body = np.where(valid[list(idx), None], pts[list(idx)], np.nan)
        return tuple(np.asarray(a["points"], dtype=float) for a in fitted_arcs(kind, body))

    def events_until(self, k: int, limit: int) -> list[SessionEvent]:
        """The last ``limit`` recorded events at or before row ``k``."""
        step = int(self.steps[k])
        return [e for e in self.events if e.step <= step][-limit:]


def load_replay(directory: str | pathlib.Path) -> ReplayData:
    """Load a recording folder for replay.

    Raises:
        RecordingError: the folder is missing or damaged (the message says what).
        ValueError: the recording holds no steps.
    """
    from app.backend.recording import load_recording

    rec = load_recording(directory)
    table = rec.steps
    if len(table) == 0:
        raise ValueError(f"{rec.directory.name} holds no control steps")
    names = list(rec.meta.marker_names)
    roles = dict(rec.meta.config.get("roles", {})) if isinstance(rec.meta.config, dict) else {}
    m = 1 + max((int(c.split("_")[1]) for c in table.columns if c.startswith("u_")), default=-1)
    points = (
        np.stack(
            [np.stack([_col(table, f"u_{p}"), _col(table, f"v_{p}")], axis=1) for p in range(m)],
            axis=1,
        )
        if m
        else np.zeros((len(table), 0, 2))
    )
    valid = (
        np.stack([_col(table, f"valid_{p}", 0.0) > 0.5 for p in range(m)], axis=1)
        if m
        else (np.zeros((len(table), 0), bool))
    )
    nd = 1 + max(
        (int(c.split("_")[2]) for c in table.columns if c.startswith("gamma_d_")), default=-1
    )
    gamma_d = (
        np.stack([_col(table, f"gamma_d_{i}") for i in range(nd)], axis=1)
        if nd
        else np.full((len(table), 2), np.nan)
    )
    frames: dict[int, bytes] = {}
    for step, _stamp, jpeg in rec.iter_frames():
        frames[int(step)] = jpeg
    frame_steps = sorted(frames)
    resolution = (0, 0)
    if frame_steps:
        h, w = decode_jpeg(frames[frame_steps[0]]).shape[:2]
        resolution = (w, h)
    t = _col(table, "t_s")
    t0 = t[np.isfinite(t)][0] if np.any(np.isfinite(t)) else 0.0
    strs = {
        k: [str(x) for x in table[k]] if k in table.columns else [""] * len(table)
        for k in ("goal_kind", "phase", "state")
    }
    return ReplayData(
        name=rec.directory.name,
        steps=table["step"].to_numpy(dtype=np.int64),
        t=t - t0,
        ede=_col(table, "ede"),
        ymm=_col(table, "ymm"),
        points=points,
        valid=valid,
        gamma_d=gamma_d,
        goal_kind=strs["goal_kind"],
        phase=strs["phase"],
        state=strs["state"],
        tip=int(roles["tip"][0])
        if roles.get("tip")
        else (names.index("tip") if "tip" in names else max(0, m - 1)),
        curvature=tuple(int(i) for i in roles.get("curvature", ())),
        frame_steps=frame_steps,
        frames=frames,
        events=list(rec.events),
        resolution=resolution,
        roles={k: tuple(int(i) for i in v) for k, v in roles.items()},
    )


@dataclasses.dataclass
class ReplayCursor:
    """Play / pause / scrub over ``T`` rows, advanced in recorded session time."""

    t: np.ndarray
    """Session time per row, s (non-decreasing)."""
    index: int = 0
    """Current row."""
    playing: bool = False
    """Advancing with wall time."""
    speed: float = 1.0
    """Replay speed, x real time."""
    _clock: float = 0.0

    def seek(self, index: int) -> int:
        """Jump to a row (clipped); keeps playing if it was."""
        self.index = int(np.clip(index, 0, len(self.t) - 1))
        self._clock = float(self.t[self.index]) if np.isfinite(self.t[self.index]) else 0.0
        return self.index

    def play(self) -> None:
        """Start advancing (from the start when at the end)."""
        if self.index >= len(self.t) - 1:
            self.seek(0)
        self.playing = True
        self._clock = float(self.t[self.index]) if np.isfinite(self.t[self.index]) else 0.0

    def pause(self) -> None:
        """Stop advancing."""
        self.playing = False

    def advance(self, dt_s: float) -> bool:
        """Move on by ``dt_s`` wall seconds x speed; True when the row changed."""
        if not self.playing:
            return False
        self._clock += dt_s * self.speed
        t = np.where(np.isfinite(self.t), self.t, -np.inf)
        new = int(np.searchsorted(t, self._clock, side="right") - 1)
        new = int(np.clip(new, 0, len(self.t) - 1))
        if new >= len(self.t) - 1:
            self.playing = False
        changed = new != self.index
        self.index = new
        return changed
