"""The session recorder: a :class:`SessionSink` writing MCAP + ``.rrd`` + manifest.

The control thread only enqueues (:meth:`Recorder.write` costs a few µs: a bounded
``multiprocessing`` queue, pickled by its feeder thread); the logger process
(:mod:`.logger_process`) does the encoding and the file I/O and, when configured, serves
the live Rerun viewer. When the logger falls behind, frames are dropped first (counted),
then whole steps (counted); control is never delayed unless ``lossless`` is set.
"""

from __future__ import annotations

import atexit
import dataclasses
import logging
import queue
import threading
import time
import weakref
from pathlib import Path
from typing import NamedTuple

from app.backend.engine.telemetry import SessionEvent, StepRecord
from app.backend.recording import logger_process as lp
from app.backend.recording.config import RecorderConfig
from app.backend.recording.errors import RecordingError
from app.backend.recording.logger_client import LoggerClient
from app.backend.recording.manifest import (
    MCAP_FILE,
    build_manifest,
    finish_manifest,
    read_manifest,
    write_manifest,
)
from app.backend.recording.meta import SessionMeta, recording_dir_name

_log = logging.getLogger(__name__)


class _Counts(NamedTuple):
    """What happened to the records handed to the recorder in this session."""

    given: int
    """Step records handed over (``outcome.steps``)."""
    sent: int
    """Steps and events put on the logger's queue."""
    dropped: int
    """Steps and events dropped (queue full)."""
    in_flight: bool
    """A step is being handed over right now."""


class RecorderHealth(NamedTuple):
    """Counters of the open session (cheap to read: shared memory, no round trip)."""

    open: bool
    """A session is being recorded."""
    directory: Path | None
    """Its folder."""
    steps_sent: int
    """Steps handed to the logger."""
    steps_dropped: int
    """Steps dropped because the queue was full (missing from every file)."""
    frames_dropped: int
    """Camera frames dropped from steps because the queue was filling up."""
    steps_written: int
    """Steps in the MCAP."""
    frames_written: int
    """Frames in the MCAP."""
    rerun_frames_skipped: int
    """Frames left out of the Rerun log because the logger was behind."""
    write_errors: int
    """Write failures reported by the logger (disk full ...)."""
    steps_lost: int
    """Steps that reached the logger after the MCAP had failed."""
    queue_length: int
    """Items waiting for the logger now."""
    logger_alive: bool
    """The logger process is running."""


def _unique_dir(path: Path) -> Path:
    candidate, k = path, 2
    while candidate.exists():
        candidate, k = path.with_name(f"{path.name}-{k}"), k + 1
    return candidate


class Recorder:
    """Records sessions; one logger process for the recorder's lifetime."""

    def __init__(self, config: RecorderConfig | None = None) -> None:
        """Nothing starts until :meth:`start` or the first :meth:`open`."""
        self.config = config or RecorderConfig()
        c = self.config
        self._strip_at = max(1, int(c.strip_frames_at * c.queue_size))
        self._client: LoggerClient | None = None
        self._session_no = 0
        self._directory: Path | None = None
        self._given_dir_used = False
        self._accepting = self._closing = False
        self._frames_dropped = 0
        self._counts = _Counts(0, 0, 0, False)
        self._writer = 0  # thread ident of the last write()
        self._last_step = 0
        ref = weakref.ref(self)
        atexit.register(lambda: (r := ref()) is not None and r._at_exit())

    # -- process ---------------------------------------------------------------------------
    def start(self) -> None:
        """Start the logger process (and the live viewer); idempotent.

        Raises:
            RecordingError: it did not start (a viewer port is taken, ...).
        """
        if self._client is None or not self._client.alive():
            self._client = LoggerClient(self.config)

    @property
    def viewer_url(self) -> str | None:
        """URL of the live Rerun viewer (None without a viewer or before :meth:`start`)."""
        return self._client.url if self._client is not None else None

    @property
    def logger_pid(self) -> int | None:
        """PID of the logger process (for CPU accounting), or None."""
        return self._client.pid if self._client is not None else None

    # -- SessionSink ------------------------------------------------------------------------
    def _session_dir(self, meta: SessionMeta) -> Path:
        c = self.config
        if c.directory is not None and not self._given_dir_used:
            d = Path(c.directory)
            if (d / MCAP_FILE).is_file():
                raise RecordingError(
                    f"{d} already holds a recording ({MCAP_FILE}); choose an empty or new folder"
                )
            return d
        return _unique_dir(Path(c.root) / recording_dir_name(meta))

    def open(self, meta: SessionMeta) -> None:
        """Start recording a session (closing one still open with outcome ``superseded``).

        Raises:
            RecordingError: the folder cannot be created or written, the disk is full, or
                the logger failed; nothing is recorded then.
        """
        if self._accepting:
            _log.warning("Recorder.open while %s is open: closing it first", self._directory)
            self.close({"status": "superseded"})
        directory = self._session_dir(meta)
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(
                f"cannot create the recording folder {directory}: {exc.strerror or exc}"
            ) from exc
        write_manifest(directory, build_manifest(meta, rrd=self.config.rrd))
        self.start()
        assert self._client is not None
        self._session_no += 1
        cmd = ("open", self._session_no, meta.to_dict(), str(directory), self.config.rrd)
        kind, info = self._client.request(
            cmd, ("opened", "error"), self.config.start_timeout_s, "open"
        )
        if kind == "error":
            raise RecordingError(info)
        self._given_dir_used = self._given_dir_used or self.config.directory is not None
        self._directory = directory
        self._frames_dropped = 0
        self._counts = _Counts(0, 0, 0, False)
        self._closing, self._accepting = False, True

    @property
    def directory(self) -> Path | None:
        """Folder of the open (or last) session."""
        return self._directory

    def write(self, rec: StepRecord) -> None:
        """Enqueue one step; never blocks (unless ``lossless``), never raises."""
        if not self._accepting or self._client is None:
            return
        self._last_step, self._writer = rec.step, threading.get_ident()
        q, lossless = self._client.queue, self.config.lossless
        if rec.frame is not None and not lossless and q.qsize() >= self._strip_at:
            rec = dataclasses.replace(rec, frame=None)
            self._frames_dropped += 1
        item = (self._session_no, "step", rec, 0.0)
        # the counters change in single assignments of one tuple, so that a close() from a
        # signal handler that interrupts this call (or from another thread) sees the step
        # either not given, given and in flight, or given and accounted for
        g, sent, dropped, _ = self._counts
        self._counts = _Counts(g, sent, dropped, True)
        try:
            if lossless:
                q.put(item, timeout=self.config.lossless_timeout_s)
            else:
                q.put_nowait(item)
            self._counts = _Counts(g + 1, sent + 1, dropped, False)
        except queue.Full:
            self._counts = _Counts(g + 1, sent, dropped + 1, False)

    def write_event(self, ev: SessionEvent) -> None:
        """Enqueue an event that is not part of a step record (a goal set while idle ...)."""
        if not self._accepting or self._client is None:
            return
        try:
            self._client.queue.put((self._session_no, "event", ev, time.time()), timeout=1.0)
            c = self._counts
            self._counts = c._replace(sent=c.sent + 1)
        except queue.Full:
            c = self._counts
            self._counts = c._replace(dropped=c.dropped + 1)

    def close(self, outcome: dict) -> dict | None:
        """Finish the session's files and manifest; returns the manifest. Idempotent.

        Safe to call from a signal handler: it does not touch the data queue's lock.
        """
        if not self._accepting or self._closing or self._client is None:
            return None
        self._closing, self._accepting = True, False
        c = self._settled_counts()
        # a step still being handed over counts as given and dropped: it may or may not reach
        # the files (never beyond what was given), and the logger waits only for `sent`
        given, dropped = c.given + c.in_flight, c.dropped + c.in_flight
        # one meaning everywhere: the step records this session produced (sent to the logger)
        outcome = {**outcome, "steps": given}
        extra = {
            "steps_sent": c.sent,
            "steps_dropped": dropped,
            "frames_dropped": self._frames_dropped,
        }
        cmd = ("close", self._session_no, dict(outcome), c.sent, extra)
        try:
            _, manifest = self._client.request(
                cmd, ("closed",), self.config.close_timeout_s, "close"
            )
            return manifest
        except RecordingError as exc:
            return self._close_without_logger(outcome, extra, str(exc))

    def _settled_counts(self) -> _Counts:
        """The counters once a write in another thread has finished handing its step over
        (at most 1 s); a close that interrupted a write in its own thread takes them as
        they are."""
        deadline = time.monotonic() + 1.0
        while self._counts.in_flight and self._writer != threading.get_ident():
            if time.monotonic() > deadline:
                break
            time.sleep(0.001)
        return self._counts

    def _close_without_logger(self, outcome: dict, extra: dict, why: str) -> dict | None:
        """The logger is gone: record the outcome in the manifest ourselves."""
        _log.error(
            "recording %s: %s; the MCAP may lack its footer (still readable)", self._directory, why
        )
        assert self._directory is not None
        try:
            stats = {**extra, "logger_failure": why, "mcap_complete": False}
            done = finish_manifest(
                read_manifest(self._directory),
                end_time_s=time.time(),
                outcome=dict(outcome),
                stats=stats,
                directory=self._directory,
                cut={
                    "reason": f"the logger process failed ({why})",
                    "detected_by": "recorder",
                    "last_step": self._last_step,
                },
            )
            write_manifest(self._directory, done)
            return done
        except RecordingError as exc:
            _log.error("%s", exc)
            return None

    # -- monitoring -------------------------------------------------------------------------
    def health(self) -> RecorderHealth:
        """Counters of the open session."""
        cl = self._client
        c = [cl.counter(i) for i in range(lp.N_COUNTERS)] if cl else [0] * lp.N_COUNTERS
        return RecorderHealth(
            self._accepting,
            self._directory,
            self._counts.sent,
            self._counts.dropped,
            self._frames_dropped,
            c[lp.STEPS_WRITTEN],
            c[lp.FRAMES_WRITTEN],
            c[lp.RERUN_FRAMES_SKIPPED],
            c[lp.WRITE_ERRORS],
            c[lp.STEPS_LOST],
            cl.qsize() if cl else 0,
            bool(cl and cl.alive()),
        )

    def drain_events(self) -> list[SessionEvent]:
        """Problems the logger reported since the last call, as events of kind ``recording``."""
        if self._client is None:
            return []
        return [
            SessionEvent(
                step=self._last_step,
                t_s=float("nan"),
                kind="recording",
                level=level,
                message=message,
            )
            for level, message in self._client.reports()
        ]

    # -- lifetime ---------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 10.0) -> None:
        """Close the open session and stop the logger process; idempotent."""
        self.close({"status": "shutdown"})
        client, self._client = self._client, None
        if client is not None:
            client.shutdown(timeout_s)

    def _at_exit(self) -> None:
        if self._accepting:
            self.close({"status": "exited", "reason": "the program exited without close()"})
        self.shutdown()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
