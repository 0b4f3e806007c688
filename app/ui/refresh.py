"""The GUI thread: push every new camera frame once, and refresh the status at its own rate.

The thread sleeps on the engine's sample notification (``SessionEngine.wait_sample``), so a
camera frame goes to the browsers as soon as the camera loop publishes it, and each frame
once. (A thread ticking at the camera's own 25 Hz beats against it: some frames were sent
twice, others never, ~20 Hz in all.) Between frames it wakes for the status tick
(``status_hz``: status, plots, event log, roles, 3-D view, and the overlay of a still
camera) and, while a browser replays a recording, for the replay ticks (``image_hz``).
``image_hz`` also caps the live image rate: a frame that arrives sooner than ``1/image_hz``
after the previous push waits, and only the newest waiting frame is sent.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any

log = logging.getLogger(__name__)


class RefreshThread:
    """Runs :meth:`run` in a daemon thread over one console."""

    def __init__(self, console: Any) -> None:
        self.console = console
        self.ticks = 0
        """Status ticks done."""
        self.frame_wakeups = 0
        """Wake-ups on a new camera sample."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ddpmi-gui", daemon=True)

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop and join the thread (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)

    def _wait_frame(self, seen: int | None, timeout_s: float) -> Any:
        """The newest sample if its index is not ``seen`` (waits up to ``timeout_s``)."""
        return self.console.engine.wait_sample(seen, timeout_s)

    def _run(self) -> None:
        gui = self.console.gui
        min_gap, status_period = 1.0 / gui.image_hz, 1.0 / gui.status_hz
        next_status = next_replay = time.monotonic()
        earliest_image, seen, last_replay = -math.inf, None, time.monotonic()
        while not self._stop.is_set():
            try:
                now = time.monotonic()
                replaying = any(s.replay is not None for s in self.console.all_sessions())
                wake = min(next_status, next_replay) if replaying else next_status
                if not replaying:
                    last_replay = now  # a replay starts from its cursor, not from a jump
                if now < earliest_image:  # image rate cap: wait, then take the newest frame
                    self._stop.wait(max(0.0, min(earliest_image, wake) - now))
                    sample = self._wait_frame(seen, 0.0)
                else:
                    sample = self._wait_frame(seen, max(0.0, wake - now))
                now = time.monotonic()
                if sample is not None and now >= earliest_image:
                    seen = sample.index
                    self.frame_wakeups += 1
                    self.console.push_frame(now)
                    earliest_image = now + min_gap
                if replaying and now >= next_replay:
                    self.console.replay_tick(now - last_replay)
                    last_replay = now
                    next_replay = max(next_replay + min_gap, now)
                if now >= next_status:
                    self.console.status_tick(now)
                    self.ticks += 1
                    # A late tick (load) re-bases: a burst of status ticks helps nobody.
                    next_status = max(next_status + status_period, now)
            except Exception:  # noqa: BLE001 - the GUI thread must survive anything
                log.exception("GUI refresh failed")
                self._stop.wait(status_period)
