"""The logger process: MCAP, ``.rrd`` and the live viewer, away from the control thread.

Started with the *spawn* method (Rerun streams do not survive ``fork``) by
:class:`app.backend.recording.recorder.Recorder`, it lives across sessions so the viewer's
ports stay bound. Messages:

* data queue (bounded): ``(session_no, kind, payload, wall_time_s)`` with ``kind`` ``"step"``
  (a :class:`StepRecord`) or ``"event"`` (a :class:`SessionEvent`);
* control pipe: ``("open", no, meta_dict, dir, rrd)`` -> ``("opened", info)`` | ``("error", msg)``;
  ``("close", no, outcome, n_sent)`` -> ``("closed", manifest)``; ``("shutdown",)``;
* report queue: ``(level, message)`` from the logger to the parent.

The process ignores SIGINT (the parent closes the session on Ctrl-C). On SIGTERM it gives a
living parent :data:`TERM_GRACE_S` to close the session itself (a SIGTERM to the whole process
group, from ``timeout`` or systemd, reaches both: the parent's close carries the real outcome),
then closes the open session properly and exits; so it does when the parent dies (SIGKILL).
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import queue
import signal
import time
from typing import Any

from app.backend.recording.meta import SessionMeta
from app.backend.rerun_log.config import RerunLogConfig, ViewerConfig

#: After SIGTERM, how long a living parent has to close the session itself, s.
TERM_GRACE_S = 5.0

#: Indices into the shared counter array.
STEPS_WRITTEN, FRAMES_WRITTEN, RERUN_FRAMES_SKIPPED, WRITE_ERRORS, STEPS_LOST = range(5)
N_COUNTERS = 5


@dataclasses.dataclass(frozen=True)
class LoggerSettings:
    """What the logger process needs to know (picklable)."""

    rerun: RerunLogConfig
    """Rerun logging settings."""
    viewer: ViewerConfig | None
    """Serve the live viewer with these ports, or None for files only."""
    flush_interval_s: float
    """MCAP flush period, s (the crash-loss bound)."""
    jpeg_quality: int
    """JPEG quality of ``/camera/image/compressed``."""
    skip_frames_backlog: int
    """Queue length above which frames are left out of the Rerun log."""
    drain_timeout_s: float
    """At close, how long to wait for queued steps that have stopped arriving, s."""


class _Loop:
    """State of the logger's main loop."""

    def __init__(
        self, settings: LoggerSettings, data_q: Any, ctrl: Any, reports: Any, counters: Any
    ) -> None:
        self.s, self.q, self.ctrl, self.reports, self.counters = (
            settings,
            data_q,
            ctrl,
            reports,
            counters,
        )
        self.live: Any = None
        self.session: Any = None
        self.session_no = -1
        self.received = 0
        self.stop_reason: str | None = None

    def report(self, level: str, message: str) -> None:
        try:
            self.reports.put_nowait((level, message))
        except (queue.Full, OSError, ValueError):
            pass
        if level == "error":
            self.counters[WRITE_ERRORS] += 1

    # -- commands ---------------------------------------------------------------------------
    def open(self, no: int, meta_dict: dict, directory: str, rrd: bool) -> tuple:
        from app.backend.recording.errors import RecordingError
        from app.backend.recording.session_writer import SessionWriter

        if self.session is not None:
            self.finish({"status": "superseded"}, {})
        try:
            self.session = SessionWriter(
                directory,
                SessionMeta.from_dict(meta_dict),
                rrd=rrd,
                live_uri=self.live.uri if self.live else None,
                rerun_cfg=self.s.rerun,
                jpeg_quality=self.s.jpeg_quality,
                flush_interval_s=self.s.flush_interval_s,
                report=self.report,
            )
        except RecordingError as exc:
            return ("error", str(exc))
        self.session_no, self.received = no, 0
        for i in range(N_COUNTERS):
            self.counters[i] = 0
        return ("opened", {"directory": directory})

    def finish(self, outcome: dict, extra: dict, cut_reason: str | None = None) -> dict | None:
        if self.session is None:
            return None
        manifest = self.session.finish(outcome, extra, cut_reason=cut_reason)
        self.session = None
        return manifest

    def close(self, no: int, outcome: dict, n_sent: int, extra: dict) -> tuple:
        if no == self.session_no and self.session is not None:
            last, deadline = self.received, time.monotonic() + self.s.drain_timeout_s
            while self.received < n_sent and time.monotonic() < deadline:
                self.pump(timeout=0.05)
                if self.received != last:  # still arriving: keep waiting
                    last, deadline = self.received, time.monotonic() + self.s.drain_timeout_s
            extra = {**extra, "steps_never_received": max(0, n_sent - self.received)}
        return ("closed", self.finish(outcome, extra))

    # -- data -------------------------------------------------------------------------------
    def pump(self, timeout: float) -> None:
        """Take one item off the data queue (or wait ``timeout`` s) and write it."""
        try:
            no, kind, payload, wall = self.q.get(timeout=timeout)
        except queue.Empty:
            if self.session is not None:
                self.session.tick()
            return
        except (EOFError, OSError):  # the parent died, possibly in the middle of a message
            self.stop_reason = "parent process died (data pipe closed)"
            return
        if no != self.session_no or self.session is None:
            return  # left over from a closed session
        self.received += 1
        sess = self.session
        if kind == "step":
            behind = self.q.qsize() > self.s.skip_frames_backlog
            sess.write_step(payload, log_frame=not behind)
            st = sess.stats
            c = self.counters
            c[STEPS_WRITTEN], c[FRAMES_WRITTEN] = st.steps_written, st.frames_written
            c[RERUN_FRAMES_SKIPPED], c[STEPS_LOST] = st.rerun_frames_skipped, st.steps_lost
        else:
            sess.write_event(payload, wall)

    def handle(self, cmd: tuple) -> bool:
        """Run one control command; False when the loop must end."""
        op = cmd[0]
        if op == "open":
            self.ctrl.send(self.open(*cmd[1:]))
        elif op == "close":
            self.ctrl.send(self.close(*cmd[1:]))
        elif op == "shutdown":
            return False
        return True


def logger_main(
    settings: LoggerSettings, data_q: Any, ctrl: Any, reports: Any, counters: Any
) -> None:
    """Entry point of the logger process."""
    # Close our copy of the queue's write end: if the parent dies in the middle of sending
    # a record, reading then ends with EOF instead of waiting forever for the rest.
    data_q._writer.close()
    loop = _Loop(settings, data_q, ctrl, reports, counters)
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    term_at: list[float] = []  # monotonic time of the first SIGTERM

    def on_term(_signum: int, _frame: Any) -> None:
        if not term_at:
            term_at.append(time.monotonic())

    signal.signal(signal.SIGTERM, on_term)
    if settings.viewer is not None:
        from app.backend.recording.errors import RecordingError
        from app.backend.rerun_log.live import LiveServer

        try:
            loop.live = LiveServer(settings.viewer, settings.rerun.application_id)
        except RecordingError as exc:
            ctrl.send(("error", str(exc)))
            return
    ctrl.send(("ready", {"url": loop.live.url if loop.live else None, "pid": os.getpid()}))
    parent = mp.parent_process()
    running = True
    while running and loop.stop_reason is None:
        try:
            while running and ctrl.poll():
                running = loop.handle(ctrl.recv())
        except (EOFError, OSError):
            loop.stop_reason = "parent closed the control pipe"
            break
        loop.pump(timeout=0.05)
        if parent is not None and not parent.is_alive():
            loop.stop_reason = "parent process died"
        elif term_at and (parent is None or time.monotonic() - term_at[0] > TERM_GRACE_S):
            loop.stop_reason = "logger received SIGTERM"
    if loop.session is not None:
        reason = loop.stop_reason or "logger shut down"
        status = "aborted" if "died" in reason or "pipe" in reason else "terminated"
        deadline = time.monotonic() + settings.drain_timeout_s
        before = loop.stop_reason
        while loop.q.qsize() > 0 and time.monotonic() < deadline:  # keep what was queued
            loop.pump(timeout=0.01)
            if loop.stop_reason != before:
                break  # the data pipe ended
        steps = loop.session.stats.steps_written
        loop.finish({"status": status, "reason": reason, "steps": steps}, {}, cut_reason=reason)
    if loop.live is not None:
        loop.live.close()
