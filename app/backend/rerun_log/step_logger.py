"""Log one :class:`StepRecord` at a time to a Rerun ``RecordingStream`` (entities as in
:mod:`.blueprint`). Used by the logger process live and by ``ddpmi replay --mode view``.

Must run in the thread that owns the stream's time cursor: ``step`` and ``time`` are set
here, per step (Rerun's time is thread-local).
"""

from __future__ import annotations

import collections
import math

import numpy as np
import rerun as rr

from app.backend.engine.telemetry import SessionEvent, StepRecord
from app.backend.recording.meta import SessionMeta
from app.backend.rerun_log import blueprint as bp
from app.backend.rerun_log.config import LiveStreamConfig, RerunLogConfig
from app.backend.rerun_log.geometry import circle_polyline, circumcircle, shape_points
from app.backend.rerun_log.video import H264Encoder, encode_jpeg

_MARKER_COLORS = np.array(
    [[255, 64, 64], [64, 220, 64], [64, 128, 255], [255, 220, 0], [255, 0, 255], [0, 255, 255]],
    dtype=np.uint8,
)
_LEVELS = {"info": "INFO", "warning": "WARN", "warn": "WARN", "error": "ERROR"}
_SHAPE_GOALS = ("curvature", "radius")


def _role(meta: SessionMeta, role: str) -> list[int] | None:
    """Marker indices of ``role`` (``tip``, ``curvature``) recorded in ``config.roles``."""
    roles = meta.config.get("roles") if isinstance(meta.config, dict) else None
    idx = roles.get(role) if isinstance(roles, dict) else None
    return [int(i) for i in idx] if idx else None


def _tip_index(meta: SessionMeta, m: int) -> int:
    """The tip marker: its role, else the one named ``tip``, else the last (base to tip)."""
    tip = _role(meta, "tip")
    if tip and tip[0] < m:
        return tip[0]
    names = list(meta.marker_names)
    return names.index("tip") if "tip" in names and names.index("tip") < m else m - 1


def _shape_points(meta: SessionMeta, pts: np.ndarray) -> np.ndarray:
    """The three points the curvature goal uses (their role, else first/middle/last)."""
    idx = _role(meta, "curvature")
    if idx and len(idx) == 3 and max(idx) < len(pts):
        return pts[idx]
    return shape_points(pts)


class StepLogger:
    """Turns steps and events into Rerun entities; keeps the trace and change detectors."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        meta: SessionMeta,
        cfg: RerunLogConfig,
        *,
        live: LiveStreamConfig | None = None,
    ) -> None:
        """Log the static parts (series names, video codec) once.

        Args:
            live: thin the stream for a live viewer (camera frames at ``live.image_hz``,
                overlays only with a frame); None: log every step in full (the ``.rrd``).
        """
        self.rec, self.meta, self.cfg, self.live = rec, meta, cfg, live
        self._last_frame_wall_s = -math.inf
        self._trace: collections.deque[tuple[float, float]] = collections.deque(
            maxlen=cfg.trace_length
        )
        self._last_frame: int | None = None
        self._last_state: dict[str, str] = {}
        self._shown: set[str] = set()
        self._encoder: H264Encoder | None = None
        self._styled = False
        self.frames_logged = 0
        rec.log(bp.THETA, rr.SeriesLines(names=list(meta.joint_names)), static=True)
        rec.log(bp.DTHETA, rr.SeriesLines(names=[f"Δ{j}" for j in meta.joint_names]), static=True)
        rec.log(bp.EDE, rr.SeriesLines(names=["EDE"], colors=[[230, 80, 40]]), static=True)
        rec.log(bp.YMM, rr.SeriesLines(names=["YMM"], colors=[[40, 120, 230]]), static=True)
        if cfg.video == "h264":
            rec.log(bp.CAMERA, rr.VideoStream(codec=rr.VideoCodec.H264), static=True)

    def _style_jacobian(self, rows: int, cols: int) -> None:
        names = [f"J[{i},{j}]" for i in range(rows) for j in range(cols)]
        self.rec.log(bp.JACOBIAN, rr.SeriesLines(names=names), static=True)
        self._styled = True

    def set_time(self, step: int, wall_time_s: float) -> None:
        """Point the stream's cursor at ``step`` / ``wall_time_s`` (this thread only)."""
        self.rec.set_time("step", sequence=int(step))
        self.rec.set_time("time", timestamp=float(wall_time_s))

    def log_step(
        self, r: StepRecord, *, jpeg: bytes | None = None, with_frame: bool = True
    ) -> bool:
        """Log ``r``; returns True when a new camera frame was logged.

        Args:
            r: the step.
            jpeg: the frame already encoded as JPEG (reused when ``video == "jpeg"``).
            with_frame: False to skip the image (the logger is behind: frames go first).
        """
        rec = self.rec
        self.set_time(r.step, r.wall_time_s)
        logged = with_frame and self._frame_due(r) and self._log_frame(r, jpeg)
        # Live, the overlays go with the frame they are drawn on (the trace keeps growing).
        self._log_overlays(r, emit=self.live is None or logged)
        rec.log(bp.EDE, rr.Scalars(float(r.ede)))
        rec.log(bp.YMM, rr.Scalars(float(r.ymm)))
        rec.log(bp.THETA, rr.Scalars(np.asarray(r.theta, dtype=np.float64)))
        rec.log(bp.DTHETA, rr.Scalars(np.asarray(r.dtheta, dtype=np.float64)))
        jac = np.atleast_2d(np.asarray(r.jacobian, dtype=np.float64))
        if not self._styled:
            self._style_jacobian(*jac.shape)
        rec.log(bp.JACOBIAN, rr.Scalars(jac.reshape(-1)))
        self._lane(bp.PHASE, str(r.phase))
        self._lane(bp.STATE, str(r.state))
        if r.contact_true is not None:
            self._lane(bp.CONTACT, "contact" if r.contact_true else "free")
        for ev in r.events:
            self.log_event(ev, r.wall_time_s, set_time=False)
        return logged

    def _lane(self, entity: str, value: str) -> None:
        if self._last_state.get(entity) != value:
            self.rec.log(entity, rr.StateChange(state=value))
            self._last_state[entity] = value

    def _frame_due(self, r: StepRecord) -> bool:
        """Live: whether ``r``'s frame is at least ``1 / image_hz`` after the last one sent."""
        if self.live is None:
            return True
        hz = self.live.image_hz
        # 1 % slack: a 25 Hz camera sampled at 5 Hz must not skip every other due frame
        return hz > 0 and r.wall_time_s - self._last_frame_wall_s >= 0.99 / hz

    def _log_frame(self, r: StepRecord, jpeg: bytes | None) -> bool:
        f = r.frame
        if f is None or f.index == self._last_frame:
            return False
        if self.cfg.video == "jpeg":
            data = jpeg if jpeg is not None else f.jpeg
            if data is None:
                data = encode_jpeg(f.image, self.cfg.jpeg_quality)
            self.rec.log(bp.CAMERA, rr.EncodedImage(contents=data, media_type="image/jpeg"))
        else:
            h, w = f.image.shape[:2]
            enc = self._encoder
            if enc is None or (enc.height, enc.width) != (h - h % 2, w - w % 2):
                enc = self._encoder = H264Encoder(
                    w, h, crf=self.cfg.h264_crf, keyframe_interval=self.cfg.keyframe_interval
                )
            for pkt in enc.encode(f.image):
                self.rec.log(
                    bp.CAMERA,
                    rr.VideoStream.from_fields(sample=pkt.data, is_keyframe=pkt.is_keyframe),
                )
        self._last_frame, self._last_frame_wall_s = f.index, r.wall_time_s
        self.frames_logged += 1
        return True

    def _show(self, entity: str, archetype: object | None) -> None:
        """Log ``archetype`` at ``entity``, or clear it once when there is nothing to show."""
        if archetype is not None:
            self.rec.log(entity, archetype)
            self._shown.add(entity)
        elif entity in self._shown:
            self.rec.log(entity, rr.Clear(recursive=False))
            self._shown.discard(entity)

    def _log_overlays(self, r: StepRecord, *, emit: bool = True) -> None:
        pts = np.asarray(r.points, dtype=np.float64).reshape(-1, 2)
        valid = np.asarray(r.points_valid, dtype=bool).reshape(-1) & np.isfinite(pts).all(1)
        m = len(pts)
        if m:
            tip = _tip_index(self.meta, m)
            if valid[tip]:
                self._trace.append((float(pts[tip, 0]), float(pts[tip, 1])))
        if not emit:
            return
        names = [
            self.meta.marker_names[i] if i < len(self.meta.marker_names) else f"p{i}"
            for i in range(m)
        ]
        colors = _MARKER_COLORS[np.arange(m) % len(_MARKER_COLORS)]
        self._show(
            f"{bp.CAMERA}/features",
            rr.Points2D(
                pts[valid],
                colors=colors[valid],
                radii=3.0,
                labels=[n for n, v in zip(names, valid, strict=True) if v],
            )
            if valid.any()
            else None,
        )
        truth = None
        if self.cfg.log_truth and r.true_points is not None:
            truth = rr.Points2D(
                np.asarray(r.true_points).reshape(-1, 2), radii=1.5, colors=[[255, 255, 255]]
            )
        self._show(f"{bp.CAMERA}/truth", truth)
        trace = self.live is None or self.live.trace
        self._show(
            f"{bp.CAMERA}/trace",
            rr.LineStrips2D([list(self._trace)], colors=[[255, 200, 0]], radii=1.0)
            if trace and len(self._trace) > 1
            else None,
        )
        gd = np.asarray(r.gamma_d, dtype=np.float64).reshape(-1)
        target = None
        if r.goal_kind == "target" and gd.size >= 2 and gd.size % 2 == 0 and np.isfinite(gd).all():
            target = rr.Points2D(
                gd.reshape(-1, 2),
                radii=5.0,
                colors=[[0, 255, 120]],
                labels=["target"] * (gd.size // 2),
            )
        self._show(f"{bp.CAMERA}/target", target)
        circle = None
        if r.goal_kind in _SHAPE_GOALS and m >= 3:
            sel = _shape_points(self.meta, np.where(valid[:, None], pts, np.nan))
            c = circumcircle(*sel) if np.isfinite(sel).all() else None
            if c is not None:
                circle = rr.LineStrips2D(
                    [circle_polyline(c)],
                    colors=[[255, 60, 60]],
                    radii=1.0,
                    labels=[f"r = {c.radius:.0f} px"],
                )
        self._show(f"{bp.CAMERA}/circle", circle)

    def log_event(self, ev: SessionEvent, wall_time_s: float, *, set_time: bool = True) -> None:
        """One event as a TextLog line on the event's step."""
        if set_time:
            self.set_time(ev.step, wall_time_s if math.isfinite(wall_time_s) else 0.0)
        level = _LEVELS.get(ev.level, "INFO")
        self.rec.log(bp.EVENTS, rr.TextLog(f"[{ev.kind}] {ev.message}", level=level))
