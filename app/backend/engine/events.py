"""The session's event log: what happened (goals, modes, faults, phases), for viewers and for
the next step record."""

from __future__ import annotations

import collections
import threading

from app.backend.engine.telemetry import SessionEvent


class EventLog:
    """The newest ``history`` events, and those not yet published with a step record."""

    def __init__(self, history: int) -> None:
        self._events: collections.deque[SessionEvent] = collections.deque(maxlen=history)
        self._pending: list[SessionEvent] = []
        self._lock = threading.Lock()

    def add(self, ev: SessionEvent) -> None:
        """Record ``ev`` (any thread)."""
        with self._lock:
            self._events.append(ev)
            self._pending.append(ev)

    def recent(self, limit: int) -> list[SessionEvent]:
        """The newest ``limit`` events, oldest first."""
        with self._lock:
            return list(self._events)[-limit:]

    def take_pending(self) -> tuple[SessionEvent, ...]:
        """The events since the last call (they go out with this step's record)."""
        with self._lock:
            out, self._pending = tuple(self._pending), []
        return out
