"""A bounded, thread-safe queue of :class:`~app.interfaces.arm.ArmEvent` with per-key throttling."""

from __future__ import annotations

import collections
import threading
import time

from app.interfaces.arm import ArmEvent


class EventLog:
    """Collects events from transport threads until :meth:`drain` is called.

    Args:
        maxlen: Events kept when nobody drains (oldest dropped first).
    """

    def __init__(self, maxlen: int = 1000) -> None:
        self._events: collections.deque[ArmEvent] = collections.deque(maxlen=maxlen)
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()

    def add(
        self, level: str, message: str, *, key: str | None = None, every_s: float = 0.0
    ) -> bool:
        """Queue an event; with ``key``, at most one per ``every_s`` seconds. True if queued."""
        now = time.monotonic()
        with self._lock:
            if key is not None:
                last = self._last.get(key)
                if last is not None and now - last < every_s:
                    return False
                self._last[key] = now
            self._events.append(ArmEvent(level=level, message=message, stamp_s=now))
        return True

    def rearm(self, key: str) -> None:
        """Let the next event with ``key`` through at once (the condition cleared)."""
        with self._lock:
            self._last.pop(key, None)

    def drain(self) -> list[ArmEvent]:
        """Return and clear the queued events."""
        with self._lock:
            out = list(self._events)
            self._events.clear()
        return out
