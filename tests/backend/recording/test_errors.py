"""Bad folders, full disks and damaged files give clear errors, never a hang or silent loss."""

from __future__ import annotations

import json
import shutil

import pytest

from app.backend.cli.export import main as export_main
from app.backend.recording.config import RecorderConfig
from app.backend.recording.errors import (
    RecordingDamagedError,
    RecordingError,
    RecordingMissingError,
)
from app.backend.recording.reader import load_recording
from app.backend.recording.recorder import Recorder
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps


def test_missing_folder_and_files_are_named(recorded, tmp_path):
    with pytest.raises(RecordingMissingError, match="does not exist"):
        load_recording(tmp_path / "nope")
    d = tmp_path / "copy"
    shutil.copytree(recorded.directory, d)
    (d / "session.mcap").unlink()
    with pytest.raises(RecordingMissingError, match="session.mcap is missing"):
        load_recording(d)
    (d / "manifest.json").unlink()
    with pytest.raises(RecordingMissingError, match="manifest.json is missing"):
        load_recording(d)


def test_damaged_files_are_named(recorded, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(recorded.directory, d)
    (d / "session.mcap").write_bytes(b"this is not an mcap file at all")
    with pytest.raises(RecordingDamagedError, match="session.mcap is not an MCAP file"):
        load_recording(d)
    (d / "manifest.json").write_text("{ not json")
    with pytest.raises(RecordingDamagedError, match="manifest.json is damaged"):
        load_recording(d)
    (d / "session.rrd").unlink()
    shutil.copy(recorded.directory / "manifest.json", d / "manifest.json")
    shutil.copy(recorded.directory / "session.mcap", d / "session.mcap")
    assert any("session.rrd is missing" in p for p in load_recording(d).problems)


def test_export_of_a_missing_recording_exits_2_naming_it(tmp_path, capsys):
    assert export_main([str(tmp_path / "gone"), "--format", "csv"]) == 2
    assert "gone does not exist" in capsys.readouterr().err


def test_unwritable_folder_raises_at_open(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    rec = Recorder(RecorderConfig(directory=blocker / "sub"))
    with pytest.raises(RecordingError, match="cannot create the recording folder"):
        rec.open(synthetic_meta())
    rec.write(next(synthetic_steps(1)))  # not open: ignored, no error
    assert rec.close({"status": "x"}) is None
    rec.shutdown()


def test_full_disk_at_open_raises_recording_error(tmp_path):
    d = tmp_path / "full"
    d.mkdir()
    (d / "session.mcap").symlink_to("/dev/full")  # every write fails with ENOSPC
    with Recorder(RecorderConfig(directory=d)) as rec:
        with pytest.raises(RecordingError, match="session.mcap: No space left on device"):
            rec.open(synthetic_meta())
        assert not rec.health().open


def test_full_disk_while_writing_is_counted_reported_and_closes(tmp_path, start_child):
    d = tmp_path / "rec"
    # MCAP only and lossless: the MCAP (not the .rrd) is what fills the "disk" (the
    # process's file-size limit), at a step that does not depend on timing
    proc = start_child(
        d,
        "--fsize",
        "400000",
        "--steps",
        "400",
        "--hz",
        "400",
        "--flush",
        "0.2",
        "--no-rrd",
        "--lossless",
    )
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    lines = dict(line.split(" ", 1) for line in out.splitlines() if " " in line)
    stats, events = json.loads(lines["stats"]), json.loads(lines["events"])
    health = json.loads(lines["health"])
    assert health["write_errors"] >= 1, (health, stats, events)
    assert any(
        kind == "recording" and level == "error" and "session.mcap" in msg
        for kind, level, msg in events
    ), events
    assert stats["mcap_write_errors"] >= 1 and "File too large" in stats["first_error"]
    assert stats["steps_written"] + stats["steps_lost"] == 400 and stats["steps_dropped"] == 0
    assert stats["steps_lost"] > 0 and stats["mcap_complete"] is False
    rec = load_recording(d)  # what was written before the failure reads back
    assert 0 < len(rec.steps) <= stats["steps_written"]
    assert rec.manifest["stats"]["first_error"] == stats["first_error"]


def test_a_flooded_queue_drops_and_counts_but_never_blocks(tmp_path):
    steps = list(synthetic_steps(400, seed=5))
    with Recorder(RecorderConfig(root=tmp_path, queue_size=8, rrd=False)) as rec:
        rec.open(synthetic_meta())
        for s in steps:  # no pacing: far faster than the logger
            rec.write(s)
        h = rec.health()
        manifest = rec.close({"status": "flood"})
    assert h.steps_sent + h.steps_dropped == 400
    assert h.steps_dropped > 0 and h.frames_dropped > 0
    st = manifest["stats"]
    assert st["steps_written"] == h.steps_sent and st["steps_never_received"] == 0
    table = load_recording(rec.directory).steps
    assert len(table) == h.steps_sent  # every enqueued step is in the MCAP


def test_a_second_session_into_the_same_folder_is_refused(recorded):
    with Recorder(RecorderConfig(directory=recorded.directory)) as rec:
        with pytest.raises(RecordingError, match="already holds a recording"):
            rec.open(synthetic_meta())


def test_busy_viewer_port_is_a_clear_error(tmp_path, free_port):
    import socket

    from app.backend.rerun_log.config import ViewerConfig

    with socket.socket() as s:
        s.bind(("0.0.0.0", 0))
        s.listen()
        busy = s.getsockname()[1]
        cfg = RecorderConfig(
            root=tmp_path, viewer=ViewerConfig(web_port=busy, grpc_port=free_port())
        )
        rec = Recorder(cfg)
        with pytest.raises(RecordingError, match=f"web viewer port {busy}"):
            rec.start()
        rec.shutdown()
