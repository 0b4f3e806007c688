"""``ddpmi run --record DIR``: a recorder attached to a headless session.

Lockstep runs record losslessly (the recorder may make the simulated session wait; nothing
is dropped); real-time runs drop frames rather than delay control, as the console does.
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING, Any

from app.backend.recording import Recorder, RecorderConfig, RecordingError
from app.backend.recording.engine_meta import meta_from_engine

if TYPE_CHECKING:
    from app.backend.engine import SessionEngine


def attach_recorder(engine: SessionEngine, directory: str) -> Recorder:
    """Open a recording of ``engine``'s session in ``directory`` and add it as a sink.

    Raises:
        RecordingError: when the folder cannot be written (full disk, no permission, in use).
    """
    recorder = Recorder(
        RecorderConfig(directory=pathlib.Path(directory), lossless=engine.parts.lockstep)
    )
    try:
        recorder.open(meta_from_engine(engine))
    except BaseException:
        recorder.shutdown()
        raise
    engine.add_sink(recorder)
    return recorder


def finish_recording(recorder: Recorder | None, outcome: dict[str, Any]) -> str | None:
    """Close the files with the run's outcome; returns the recording folder (None if none)."""
    if recorder is None:
        return None
    try:
        recorder.close(outcome)
        return str(recorder.directory) if recorder.directory is not None else None
    finally:
        recorder.shutdown()


__all__ = ["RecordingError", "attach_recorder", "finish_recording"]
