"""Turn new engine events into notifications: faults and E-stops in every browser.

Notifications are per browser in viser; the watcher sends each new event of interest to
every connected browser once (errors stay until closed, warnings and successes fade).
"""

from __future__ import annotations

import time
from typing import Any

#: Event kinds announced to every browser even at level ``info``.
ANNOUNCED = {"converged": "ok", "session": "info", "control": "info"}


class EventWatcher:
    """Remembers the newest event seen and announces the ones after it."""

    def __init__(self, console: Any, window: int = 200, cooldown_s: float = 10.0) -> None:
        self.console = console
        self.window = window
        self.cooldown_s = cooldown_s
        """Warnings and "converged" of one kind are announced at most this often, s (errors,
        hand-overs and session changes always): a session hovering around ε, or frames
        arriving late under load, would otherwise bury the operator in notices (the event
        log keeps every one)."""
        self._last: Any = None
        self._last_time: dict[tuple[str, str], float] = {}
        self.announced = 0

    def new_events(self) -> list[Any]:
        """Events since the previous call (the first call only marks the position)."""
        events = self.console.engine.snapshot(self.window).events
        if not events:
            return []
        if self._last is None:
            self._last = events[-1]
            return []
        idx = next((i for i in range(len(events) - 1, -1, -1) if events[i] is self._last), None)
        self._last = events[-1]
        return events if idx is None else events[idx + 1 :]

    def check(self) -> None:
        """Notify every browser of new faults, warnings and milestones."""
        for ev in self.new_events():
            level = ev.level if ev.level in ("error", "warning") else ANNOUNCED.get(ev.kind)
            if level is None:
                continue
            now = time.monotonic()
            key = (ev.kind, level)
            throttled = level == "warning" or ev.kind == "converged"
            if throttled and now - self._last_time.get(key, -1e9) < self.cooldown_s:
                continue
            self._last_time[key] = now
            title = {
                "error": "Fault" if ev.kind != "estop" else "E-STOP",
                "warning": "Warning",
            }.get(level, ev.kind.capitalize())
            seconds = None if level == "error" else 6.0
            for s in self.console.all_sessions():
                s.notify(title, ev.message, level, seconds)
            self.announced += 1
