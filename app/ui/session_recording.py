"""Record every console session: one recording per session, reopened on ``ChooseSession``.

The engine knows sinks only through ``write`` and ``close``; a console session ends when an
operator (GUI or API) chooses another robot or scene, which changes ``engine.session_id``.
:class:`RecordingGate` is the engine's sink: it forwards a step only while the open
recording belongs to the engine's current session, so no step of a new session lands in the
previous session's files. :class:`SessionRecording` watches for the swap (its own thread)
and closes the old recording and opens the new one.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from app.backend.engine import SessionEngine
from app.backend.engine.telemetry import StepRecord

log = logging.getLogger(__name__)


class RecordingGate:
    """The engine's sink in front of a :class:`~app.backend.recording.Recorder`."""

    def __init__(self, engine: SessionEngine, recorder: Any) -> None:
        self.engine = engine
        self.recorder = recorder
        self.session: int | None = None
        """The ``session_id`` of the session being recorded (None: nothing open)."""

    def write(self, rec: StepRecord) -> None:
        """Forward one step when it belongs to the recorded session (control thread)."""
        if self.session is not None and self.engine.session_id == self.session:
            self.recorder.write(rec)

    def close(self, outcome: dict) -> Any:
        """Close the open recording (the engine calls this when it closes)."""
        self.session = None
        return self.recorder.close(outcome)


class SessionRecording:
    """Opens a recording for each session of ``engine`` (see the module docstring)."""

    def __init__(self, engine: SessionEngine, recorder: Any, poll_s: float = 0.1) -> None:
        self.engine = engine
        self.recorder = recorder
        self.gate = RecordingGate(engine, recorder)
        self.poll_s = poll_s
        self.error: str | None = None
        """The last recording failure (shown to operators), or None."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._attempted: int | None = None

    @property
    def directory(self) -> Any:
        """Folder of the open recording, or None."""
        return self.recorder.directory if self.gate.session is not None else None

    def open_current(self) -> None:
        """Open a recording of the engine's current session (closing a previous one)."""
        from app.backend.recording.engine_meta import meta_from_engine
        from app.backend.recording.errors import RecordingError

        with self._lock:
            session = self.engine.session_id
            self._attempted = session
            if self.gate.session is not None:
                self.gate.session = None
                self.recorder.close({"status": "session changed", "steps": self.engine.step_index})
            try:
                self.recorder.open(meta_from_engine(self.engine))
            except (RecordingError, OSError, ValueError) as exc:
                self.error = f"recording failed: {exc}"
                log.error("%s", self.error)
                self.engine.report("recording", self.error, "error")
                return
            self.error = None
            self.gate.session = session
            self.engine.report("recording", f"recording to {self.recorder.directory}")

    def start(self) -> None:
        """Open the first recording and watch for session changes."""
        self.engine.add_sink(self.gate)
        self.open_current()
        self._thread = threading.Thread(target=self._watch, name="ddpmi-recording", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._stop.wait(self.poll_s):
            try:
                if self.engine.session_id != self._attempted:
                    self.open_current()
                for ev in self.recorder.drain_events():
                    self.engine.report(ev.kind, ev.message, ev.level)
            except Exception as exc:  # noqa: BLE001 - the watcher must not die
                log.exception("recording watcher: %s", exc)

    def stop(self) -> None:
        """Stop watching (the engine's close() closes the open recording)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
            self._thread = None
