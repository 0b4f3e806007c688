"""Recording faults during a running session: a full disk or an unwritable recordings folder
gives a clear error and pauses the session (the arm holds); what was written reads back.

The session records as the console does (:class:`app.ui.session_recording.SessionRecording`
in front of a :class:`Recorder`). The full disk is the logger process's file-size limit
(``RLIMIT_FSIZE`` set on it with ``prlimit``: writes past it fail with EFBIG, as on a full
disk). SIGKILL at any moment: tests/backend/recording/test_crash_safety.py.
"""

from __future__ import annotations

import time

import psutil
import pytest

from app.backend.engine.telemetry import EngineState
from app.backend.recording.config import RecorderConfig
from app.backend.recording.reader import load_recording
from app.backend.recording.recorder import Recorder
from app.ui.session_recording import SessionRecording

from .conftest import events, held, run, start


def _run_until_paused(engine, max_steps: int = 900) -> list:
    recs = []
    for _ in range(max_steps):
        recs.append(engine.step())
        if engine.state is EngineState.PAUSED:
            break
        time.sleep(0.005)  # the recording watcher polls every 0.1 s
    return recs


@pytest.fixture
def recorder(tmp_path):
    rec = Recorder(RecorderConfig(root=tmp_path / "recordings", flush_interval_s=0.1))
    yield rec
    rec.shutdown()


def test_a_full_disk_mid_session_pauses_and_keeps_what_was_written(make, recorder):
    engine = make("endowrist5", "free", seed=1, render=True)
    start(engine)
    session = SessionRecording(engine, recorder, poll_s=0.05)
    session.start()
    try:
        assert recorder.directory is not None
        run(engine, 10)
        logger = psutil.Process(recorder.logger_pid)
        logger.rlimit(psutil.RLIMIT_FSIZE, (300_000, psutil.RLIM_INFINITY))  # the disk fills
        recs = _run_until_paused(engine)
        assert engine.state is EngineState.PAUSED, "a recording failure must stop the session"
        errors = [e for e in events(recs, "recording") if e.level == "error"]
        assert errors and "session." in errors[0].message, [e.message for e in events(recs)]
        assert held(run(engine, 10))
    finally:
        session.stop()
        engine.close()
    rec = load_recording(recorder.directory)  # what was written before the failure reads back
    assert len(rec.steps) > 5


def test_an_unwritable_recordings_folder_is_a_clear_error_and_pauses(make, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    recorder = Recorder(RecorderConfig(root=blocker / "recordings"))
    engine = make("endowrist5", "free", seed=2)
    start(engine)
    run(engine, 5)
    session = SessionRecording(engine, recorder)
    try:
        session.open_current()
        assert session.error and "cannot create the recording folder" in session.error
        recs = run(engine, 3)
        assert engine.state is EngineState.PAUSED
        (ev,) = [e for e in events(recs, "recording") if e.level == "error"]
        assert str(blocker) in ev.message
        assert held(recs[1:] + run(engine, 5))
    finally:
        recorder.shutdown()
