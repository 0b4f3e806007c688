"""The parent's handle on the logger process: start it, talk to it, read its counters.

See :mod:`.logger_process` for the messages. Only :class:`~.recorder.Recorder` uses this.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import time
from typing import Any

from app.backend.recording import logger_process as lp
from app.backend.recording.config import RecorderConfig
from app.backend.recording.errors import RecordingError


class LoggerClient:
    """One logger process (spawn), its bounded data queue, control pipe and counters."""

    def __init__(self, config: RecorderConfig) -> None:
        """Start the process and wait until it (and the live viewer) is ready.

        Raises:
            RecordingError: it did not start (a viewer port is taken, ...).
        """
        c = config
        if c.viewer is not None:
            from app.backend.rerun_log.config import check_ports

            check_ports(c.viewer)  # here too: a clear error without starting a process
        ctx = mp.get_context("spawn")  # Rerun streams do not survive fork
        settings = lp.LoggerSettings(
            rerun=c.rerun,
            viewer=c.viewer,
            flush_interval_s=c.flush_interval_s,
            jpeg_quality=c.jpeg_quality,
            skip_frames_backlog=c.queue_size + 1 if c.lossless else max(2, c.queue_size // 4),
            drain_timeout_s=2.0,
        )
        self.queue = ctx.Queue(maxsize=c.queue_size)
        # Never wait at exit for the feeder thread: if the logger died it would wait forever
        # (sessions are closed before exit, so nothing is pending then).
        self.queue.cancel_join_thread()
        self._reports = ctx.Queue()
        self._ctrl, child = ctx.Pipe()
        self._counters = ctx.Array("q", lp.N_COUNTERS, lock=False)
        self._proc = ctx.Process(
            target=lp.logger_main,
            name="ddpmi-logger",
            daemon=True,
            args=(settings, self.queue, child, self._reports, self._counters),
        )
        self._proc.start()
        child.close()
        kind, info = self.request(None, ("ready", "error"), c.start_timeout_s, "start")
        if kind == "error":
            self._proc.join(5)
            raise RecordingError(f"the logger process did not start: {info}")
        self.url: str | None = info["url"]

    @property
    def pid(self) -> int:
        """PID of the logger process."""
        return self._proc.pid

    def alive(self) -> bool:
        """True while the process runs."""
        return self._proc.is_alive()

    def request(
        self, cmd: tuple | None, expect: tuple[str, ...], timeout_s: float, what: str
    ) -> tuple[str, Any]:
        """Send ``cmd`` (if any) and wait for a reply whose kind is in ``expect``.

        Raises:
            RecordingError: no such reply before ``timeout_s`` (or the process died).
        """
        try:
            if cmd is not None:
                self._ctrl.send(cmd)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                if self._ctrl.poll(0.05):
                    reply = self._ctrl.recv()
                    if reply[0] in expect:
                        return reply
                    continue  # a late reply to an interrupted request
                if not self._proc.is_alive():
                    break
        except (EOFError, OSError):
            pass
        state = "did not answer" if self._proc.is_alive() else "died"
        raise RecordingError(
            f"the logger process {state} during {what} (exit code {self._proc.exitcode})"
        )

    def counter(self, index: int) -> int:
        """One of the shared counters (``logger_process.STEPS_WRITTEN`` ...)."""
        return int(self._counters[index])

    def qsize(self) -> int:
        """Items waiting in the data queue."""
        return self.queue.qsize()

    def reports(self) -> list[tuple[str, str]]:
        """``(level, message)`` reports since the last call."""
        out = []
        while True:
            try:
                out.append(self._reports.get_nowait())
            except (queue.Empty, OSError, EOFError):
                return out

    def shutdown(self, timeout_s: float = 10.0) -> None:
        """Ask the process to end (it closes an open session first); then make sure."""
        try:
            self._ctrl.send(("shutdown",))
        except OSError:
            pass
        self._proc.join(timeout_s)
        if self._proc.is_alive():
            self._proc.terminate()  # SIGTERM: the logger still closes its files
            self._proc.join(lp.TERM_GRACE_S + 5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(5)
