"""One session inside the logger process: ``session.mcap`` + ``session.rrd`` + manifest.

Runs in the logger process only (see :mod:`.logger_process`); nothing here is called on
the control thread. A write error on the MCAP (disk full) stops the MCAP, is counted and
reported, and the session carries on in Rerun; the manifest names what was lost.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.backend.engine.telemetry import SessionEvent, StepRecord
from app.backend.recording import msgdefs as md
from app.backend.recording.encode import event_message, image_message, step_messages
from app.backend.recording.errors import RecordingError
from app.backend.recording.manifest import (
    MCAP_FILE,
    RRD_FILE,
    build_manifest,
    finish_manifest,
    write_manifest,
)
from app.backend.recording.mcap_writer import McapSessionWriter
from app.backend.recording.meta import SessionMeta, iso_utc
from app.backend.rerun_log.config import RerunLogConfig

_log = logging.getLogger(__name__)

#: ``report(level, message)``: how the session tells the parent about trouble.
Reporter = Callable[[str, str], None]


@dataclasses.dataclass
class SessionStats:
    """Counters of one session, as stored in the manifest."""

    steps_written: int = 0
    frames_written: int = 0
    events_written: int = 0
    rerun_frames_skipped: int = 0
    live_frames_sent: int | None = None
    """Camera frames the thinned live stream carried (None: the live viewer got the .rrd's)."""
    mcap_write_errors: int = 0
    steps_lost: int = 0
    rerun_errors: int = 0
    first_error: str | None = None
    last_step: int | None = None
    last_wall_time_s: float | None = None


class SessionWriter:
    """Owns the files of one session; every method is called from the logger's main thread."""

    def __init__(
        self,
        directory: Path,
        meta: SessionMeta,
        *,
        rrd: bool,
        live_uri: str | None,
        rerun_cfg: RerunLogConfig,
        jpeg_quality: int,
        flush_interval_s: float,
        report: Reporter,
    ) -> None:
        """Open ``session.mcap`` and the Rerun stream.

        Raises:
            RecordingError: the MCAP cannot be created (nothing is left open).
        """
        self.directory, self.meta, self.report = Path(directory), meta, report
        self.jpeg_quality, self.rerun_cfg = jpeg_quality, rerun_cfg
        self.stats = SessionStats()
        self.arm = md.arm_topics(meta.arm_namespace)
        self.manifest = build_manifest(meta, rrd=rrd)
        self._last_jpeg_index: int | None = None
        self._mcap: McapSessionWriter | None = McapSessionWriter(
            self.directory / MCAP_FILE, meta, flush_interval_s=flush_interval_s
        )
        self._rr: Any = None
        self._live_rr: Any = None
        self._loggers: list[Any] = []
        """The ``.rrd``'s step logger (every step) and the live one (thinned), if any."""
        self._live_logger: Any = None
        if rrd or live_uri:
            try:
                self._open_rerun(rrd, live_uri, rerun_cfg)
            except Exception as exc:
                self._mcap.abort()
                raise RecordingError(
                    f"cannot start the Rerun log for {self.directory}: {exc}"
                ) from exc

    def _open_rerun(self, rrd: bool, live_uri: str | None, cfg: RerunLogConfig) -> None:
        """The ``.rrd``'s stream (every step) and the live viewer's (thinned, same id)."""
        import uuid

        from app.backend.rerun_log.session_stream import open_session_stream
        from app.backend.rerun_log.step_logger import StepLogger

        rid, name = uuid.uuid4(), self.directory.name
        thin = live_uri is not None and cfg.live.thin
        if rrd or not thin:
            self._rr = open_session_stream(
                self.meta,
                cfg,
                rrd_path=self.directory / RRD_FILE if rrd else None,
                live_uri=None if thin else live_uri,
                name=name,
                recording_id=rid,
            )
            self._loggers.append(StepLogger(self._rr, self.meta, cfg))
        if thin:
            self._live_rr = open_session_stream(
                self.meta,
                cfg,
                rrd_path=None,
                live_uri=live_uri,
                name=name,
                recording_id=rid,
                flush_tick_s=cfg.live.batch_s,
            )
            self._live_logger = StepLogger(self._live_rr, self.meta, cfg, live=cfg.live)
            self._loggers.append(self._live_logger)

    # -- writing ---------------------------------------------------------------------------
    def _mcap_error(self, exc: OSError) -> None:
        self.stats.mcap_write_errors += 1
        msg = (
            f"{self.directory / MCAP_FILE}: write failed ({exc.strerror or exc}); "
            "the MCAP stops here, later steps are lost from it"
        )
        self.stats.first_error = self.stats.first_error or msg
        self.report("error", msg)
        if self._mcap is not None:
            self._mcap.abort()
            self._mcap = None

    def _jpeg(self, rec: StepRecord) -> bytes | None:
        f = rec.frame
        if f is None or f.index == self._last_jpeg_index:
            return None
        from app.backend.rerun_log.video import encode_jpeg

        self._last_jpeg_index = f.index
        return f.jpeg if f.jpeg is not None else encode_jpeg(f.image, self.jpeg_quality)

    def write_step(self, rec: StepRecord, *, log_frame: bool = True) -> None:
        """Write ``rec`` to the MCAP and log it to Rerun (the frame only if ``log_frame``)."""
        jpeg = self._jpeg(rec)
        if self._mcap is not None:
            try:
                for out in step_messages(
                    rec, self.meta.joint_names, self.meta.marker_names, self.arm
                ):
                    self._mcap.write(out)
                if jpeg is not None:
                    self._mcap.write(image_message(rec, jpeg))
                    self.stats.frames_written += 1
                for ev in rec.events:
                    self._mcap.write(event_message(ev, rec.wall_time_s))
                    self.stats.events_written += 1
                self.stats.steps_written += 1
                self.stats.last_step, self.stats.last_wall_time_s = rec.step, rec.wall_time_s
                self._mcap.flush_if_due()
            except OSError as exc:
                self._mcap_error(exc)
        else:
            self.stats.steps_lost += 1
        if self._loggers:
            if rec.frame is not None and jpeg is not None and not log_frame:
                self.stats.rerun_frames_skipped += 1
            try:
                for logger in self._loggers:
                    logger.log_step(rec, jpeg=jpeg, with_frame=log_frame)
            except Exception as exc:  # a Rerun hiccup must not stop the durable record
                self._rerun_error(exc)

    def write_event(self, ev: SessionEvent, wall_time_s: float) -> None:
        """An event outside a step record."""
        if self._mcap is not None:
            try:
                self._mcap.write(event_message(ev, wall_time_s))
                self.stats.events_written += 1
            except OSError as exc:
                self._mcap_error(exc)
        try:
            for logger in self._loggers:
                logger.log_event(ev, wall_time_s)
        except Exception as exc:
            self._rerun_error(exc)

    def _rerun_error(self, exc: Exception) -> None:
        self.stats.rerun_errors += 1
        if self.stats.rerun_errors == 1:
            self.report("warning", f"Rerun logging failed ({exc}); the MCAP continues")

    def tick(self) -> None:
        """Called when idle: keep the once-per-second flush promise."""
        if self._mcap is not None:
            try:
                self._mcap.flush_if_due()
            except OSError as exc:
                self._mcap_error(exc)

    # -- closing ---------------------------------------------------------------------------
    def _close_rerun(self) -> str | None:
        """Flush and close the Rerun stream, then compact the file; returns a note."""
        if self._rr is None and self._live_rr is None:
            return None
        from app.backend.rerun_log.session_stream import close_session_stream, optimize_rrd

        if self._live_logger is not None:
            self.stats.live_frames_sent = self._live_logger.frames_logged
        for stream in (self._live_rr, self._rr):
            if stream is None:
                continue
            try:
                close_session_stream(stream)
            except Exception as exc:
                self._rerun_error(exc)
        self._rr = self._live_rr = self._live_logger = None
        self._loggers = []
        path = self.directory / RRD_FILE
        if not (self.rerun_cfg.optimize_rrd and path.is_file()):
            return "written" if path.is_file() else None
        problem = optimize_rrd(path)
        if problem is not None:
            self.report("warning", f"{path}: {problem}; kept as written")
        return "optimized" if problem is None else problem

    def _flush_stats(self) -> dict[str, Any]:
        m = self._mcap
        if m is None:
            return {}
        return {
            "mcap_flushes": m.flushes,
            "mcap_flush_ms_total": round(m.flush_s_total * 1e3, 3),
            "mcap_flush_ms_max": round(m.flush_s_max * 1e3, 3),
            "flush_interval_s": m.flush_interval_s,
        }

    def finish(
        self, outcome: dict[str, Any], extra_stats: dict[str, Any], *, cut_reason: str | None = None
    ) -> dict[str, Any]:
        """Close both files and write the final manifest; returns it. Never raises.

        Args:
            outcome: the session's outcome (``steps`` = step records the session produced).
            extra_stats: counters of the parent (``steps_sent`` ...).
            cut_reason: set when the session ends without its owner's close (its parent
                died, SIGTERM): the manifest's ``cut`` then says why and where.
        """
        complete = self._mcap is not None
        flush_stats = self._flush_stats()
        if self._mcap is not None:
            try:
                self._mcap.finish()
            except OSError as exc:
                complete = False
                self._mcap_error(exc)
        rrd_note = self._close_rerun()
        stats = {
            **dataclasses.asdict(self.stats),
            **flush_stats,
            **extra_stats,
            "mcap_complete": complete,
            "rrd": rrd_note,
        }
        cut = None
        if cut_reason is not None:
            last_t = self.stats.last_wall_time_s
            cut = {
                "reason": cut_reason,
                "detected_by": "logger",
                "last_step": self.stats.last_step,
                "last_time": None if last_t is None else iso_utc(last_t),
                "steps_readable": self.stats.steps_written,
            }
        self.manifest = finish_manifest(
            self.manifest,
            end_time_s=time.time(),
            outcome=outcome,
            stats=stats,
            directory=self.directory,
            complete=complete,
            cut=cut,
        )
        try:
            write_manifest(self.directory, self.manifest)
        except RecordingError as exc:
            self.report("error", str(exc))
        return self.manifest
