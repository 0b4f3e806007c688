"""The interface between the session engine and whatever records or displays a session.

The engine calls ``open`` once per session, ``write`` once per control step (on the control
thread: implementations only enqueue) and ``close`` at the end.
:func:`install_signal_handlers` makes SIGTERM and SIGINT close every sink properly first.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

from app.backend.engine.telemetry import StepRecord
from app.backend.recording.meta import SessionMeta


@runtime_checkable
class SessionSink(Protocol):
    """A consumer of a session's steps."""

    def open(self, meta: SessionMeta) -> None:
        """A session starts (raise :class:`RecordingError` when it cannot be recorded)."""
        ...

    def write(self, rec: StepRecord) -> None:
        """One control step; must not block the caller (enqueue only, <= 0.2 ms)."""
        ...

    def close(self, outcome: dict) -> Any:
        """Flush and finish; idempotent; ``outcome`` is stored with the session."""
        ...


def install_signal_handlers(
    sinks: Sequence[SessionSink], signals: Sequence[int] = (signal.SIGTERM, signal.SIGINT)
) -> None:
    """Close ``sinks`` on SIGTERM / SIGINT, then continue as the previous handler would.

    After closing, a SIGINT raises ``KeyboardInterrupt`` (or calls the previous Python
    handler) and a SIGTERM exits with status 143 (128 + 15), so ``finally`` blocks and
    ``atexit`` still run. Call from the main thread (Python's rule for signal handlers).
    """
    for sig in signals:
        previous = signal.getsignal(sig)

        def handler(signum: int, frame: Any, _previous: Any = previous) -> None:
            name = signal.Signals(signum).name
            for sink in sinks:
                try:
                    sink.close({"status": "interrupted", "signal": name})
                except Exception as exc:  # one failing sink must not keep the others open
                    print(
                        f"ddpmi: closing {type(sink).__name__} on {name} failed: {exc}",
                        file=sys.stderr,
                    )
            if callable(_previous) and _previous is not signal.default_int_handler:
                _previous(signum, frame)
            elif signum == signal.SIGINT:
                raise KeyboardInterrupt
            elif _previous != signal.SIG_IGN:
                sys.exit(128 + signum)

        signal.signal(sig, handler)
