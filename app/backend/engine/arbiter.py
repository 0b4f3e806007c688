"""One command source controls the robot at a time.

The first source that sends a motion command (or asks with :class:`AcquireControl`)
holds control; other sources are read-only until the holder releases it or someone
takes it over explicitly with ``AcquireControl(force=True)``. E-stop is accepted from
every source, always.
"""

from __future__ import annotations

import threading

from app.backend.engine import commands as c

#: Commands any source may send, whoever holds control.
UNRESTRICTED = (c.EStop, c.AcquireControl, c.ReleaseControl, c.SourceGone)


class ControlDenied(PermissionError):
    """A command from a source that does not hold control."""


class Arbiter:
    """Tracks which source holds control (thread-safe)."""

    def __init__(self) -> None:
        self._holder: str | None = None
        self._lock = threading.Lock()

    @property
    def holder(self) -> str | None:
        """The source holding control, or None."""
        return self._holder

    def check(self, cmd: c.Command) -> None:
        """Grant or refuse ``cmd``; a motion command from a free console takes control.

        Raises:
            ControlDenied: when another source holds control.
        """
        if isinstance(cmd, UNRESTRICTED):
            return
        with self._lock:
            if self._holder is None:
                self._holder = cmd.source
            elif self._holder != cmd.source:
                raise ControlDenied(
                    f"read-only: control is held by {self._holder}; take it over explicitly"
                    " (AcquireControl with force) to send commands"
                )

    def acquire(self, source: str, *, force: bool) -> str:
        """Give control to ``source`` if free (or ``force``); returns a message.

        Raises:
            ControlDenied: when another source holds control and ``force`` is False.
        """
        with self._lock:
            previous = self._holder
            if previous not in (None, source) and not force:
                raise ControlDenied(f"control is held by {previous}; use force to take it over")
            self._holder = source
        if previous in (None, source):
            return f"{source} has control"
        return f"{source} took control over from {previous}"

    def release(self, source: str) -> str:
        """Give control up if ``source`` holds it."""
        with self._lock:
            if self._holder == source:
                self._holder = None
                return f"{source} released control"
        return f"{source} did not hold control"

    def forget(self, source: str) -> None:
        """A source went away (e.g. a browser tab closed): free control if it held it."""
        with self._lock:
            if self._holder == source:
                self._holder = None
