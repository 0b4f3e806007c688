"""Camera errors and the events a camera raises while it runs."""

from __future__ import annotations

import dataclasses
import threading
import time


class CameraError(RuntimeError):
    """A camera cannot be opened (missing file, no such device, unreachable stream)."""


@dataclasses.dataclass(frozen=True)
class CameraEvent:
    """Something that happened to a running camera (lost, reconnected, end of file, bad frame)."""

    level: str
    """``"error"``, ``"warning"`` or ``"info"``."""
    message: str
    """Human-readable text naming the source, e.g. ``"camera 0: no frame; reconnecting"``."""
    stamp_s: float
    """Local ``time.monotonic()`` when it happened, s."""


class EventLog:
    """Thread-safe list of :class:`CameraEvent` that a reader thread appends to."""

    def __init__(self, max_events: int = 1000) -> None:
        self._events: list[CameraEvent] = []
        self._lock = threading.Lock()
        self._max = max_events

    def add(self, level: str, message: str) -> None:
        """Record an event (the oldest are dropped beyond ``max_events``)."""
        with self._lock:
            self._events.append(CameraEvent(level, message, time.monotonic()))
            del self._events[: -self._max]

    def drain(self) -> list[CameraEvent]:
        """Return and clear the events recorded since the last call."""
        with self._lock:
            out, self._events = self._events, []
        return out
