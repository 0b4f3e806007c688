"""Crash safety: SIGKILL leaves a readable MCAP; SIGTERM / SIGINT close both files properly.

The session runs in a subprocess (``session_child.py``) at 100 steps/s. Tests wait until
the file on disk holds enough steps (the periodic flush), then signal the process.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
import rerun_bindings
from mcap.reader import make_reader

from app.backend.recording import msgdefs as md
from app.backend.recording.config import RecorderConfig
from app.backend.recording.mcap_read import scan
from app.backend.recording.reader import load_recording
from app.backend.recording.recorder import Recorder
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps

QUEUE_SIZE = 32  # session_child's queue: what may still be in flight besides the last second


def _steps_on_disk(path: Path) -> list[int]:
    if not path.is_file() or path.stat().st_size == 0:
        return []
    try:
        return [m.sequence for m in scan(path, [md.INPUT_TOPICS.measured_js]).messages]
    except Exception:  # the header may not be complete yet
        return []


def _wait_for_steps(proc, mcap: Path, n: int, timeout_s: float = 60.0) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        steps = _steps_on_disk(mcap)
        if len(steps) >= n:
            return steps
        assert proc.poll() is None, f"session process ended early: {proc.stderr.read()}"
        time.sleep(0.1)
    raise AssertionError(f"the MCAP never held {n} steps: periodic flushing is broken")


def _last_printed_step(proc) -> int:
    out = proc.stdout.read()
    return max(int(x) for x in out.split() if x.isdigit())


def test_sigkill_of_the_whole_process_tree_leaves_a_readable_mcap(tmp_path, start_child):
    d = tmp_path / "rec"
    proc = start_child(d)
    seen = _wait_for_steps(proc, d / "session.mcap", 60)
    os.killpg(proc.pid, signal.SIGKILL)  # session and logger processes at once
    proc.wait(10)
    last_written = _last_printed_step(proc)
    opening = json.loads((d / "manifest.json").read_text())
    assert opening["complete"] is False and opening["end_time_s"] is None
    assert opening["cut"] is None  # nobody was left to say so ...
    rec = load_recording(d)
    steps = rec.steps["step"].tolist()
    assert not rec.complete and rec.problems, "the reader says the file was cut short"
    assert len(steps) >= len(seen), "everything flushed before the kill reads back"
    assert steps == sorted(set(steps)) and steps[0] == 0
    # at most one flush interval (1 s = 100 steps) plus the queue was in flight
    assert last_written - steps[-1] <= 100 + QUEUE_SIZE + 10
    assert rec.manifest["outcome"] is None  # the first manifest survives
    assert rec.meta.robot == "synthetic" and len(rec.events) >= 1
    # ... so the first reader marks it: cut, and where
    on_disk = json.loads((d / "manifest.json").read_text())
    cut = on_disk["cut"]
    assert on_disk["complete"] is False and cut["detected_by"] == "reader"
    assert cut["last_step"] == steps[-1] and cut["steps_readable"] == len(steps)
    assert 0 < cut["readable_bytes"] <= cut["file_bytes"] == (d / "session.mcap").stat().st_size
    assert on_disk["files"]["mcap"]["bytes"] == cut["file_bytes"]
    assert "cut" in rec.problems[0] and "(EndOfFile: )" not in rec.problems[0]


def test_sigkill_of_the_session_process_lets_the_logger_close_the_files(tmp_path, start_child):
    d = tmp_path / "rec"
    # 640x480 frames (900 kB each): the kill most likely cuts a record in the middle of
    # the pipe, which the logger must survive (EOF, not a read that waits forever)
    proc = start_child(d, "--size", "640x480")
    _wait_for_steps(proc, d / "session.mcap", 30)
    os.kill(proc.pid, signal.SIGKILL)  # the logger survives its parent
    proc.wait(10)
    deadline = time.monotonic() + 120  # a wait, not a timing assertion (busy CI machines)
    while time.monotonic() < deadline:
        m = json.loads((d / "manifest.json").read_text())
        if m["outcome"] is not None:
            break
        time.sleep(0.1)
    assert m["outcome"]["status"] == "aborted" and "parent" in m["outcome"]["reason"]
    # the logger closed the files whole, and says the session was cut, and where
    assert m["complete"] is True and m["cut"]["detected_by"] == "logger"
    assert "parent" in m["cut"]["reason"] and m["cut"]["last_step"] >= 0
    assert m["outcome"]["steps"] == m["cut"]["steps_readable"] == m["stats"]["steps_written"]
    with open(d / "session.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None
    assert rerun_bindings.check_for_rrd_footer(str(d / "session.rrd"))


@pytest.mark.parametrize("group", [False, True], ids=["process", "process-group"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_close_both_files_properly(tmp_path, start_child, sig, group):
    # to the process group too: Ctrl-C in a terminal, `timeout` and systemd signal the
    # logger process as well, and the session's own close must still win
    d = tmp_path / "rec"
    proc = start_child(d, "--handlers")
    _wait_for_steps(proc, d / "session.mcap", 30)
    (os.killpg if group else os.kill)(proc.pid, sig)
    code = proc.wait(30)
    assert code == (143 if sig == signal.SIGTERM else 130), proc.stderr.read()
    m = json.loads((d / "manifest.json").read_text())
    outcome = {
        "status": "interrupted",
        "signal": signal.Signals(sig).name,
        "steps": m["outcome"]["steps"],
    }
    assert m["outcome"] == outcome and m["complete"] is True and m["cut"] is None
    assert m["stats"]["mcap_complete"] is True and m["stats"]["steps_never_received"] == 0
    with open(d / "session.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    assert rerun_bindings.check_for_rrd_footer(str(d / "session.rrd"))
    rec = load_recording(d)
    assert rec.complete and rec.problems == []
    assert len(rec.steps) == m["stats"]["steps_written"]
    # outcome.steps: every step the session handed over, also those dropped under load
    written, dropped = m["stats"]["steps_written"], m["stats"]["steps_dropped"]
    assert written <= m["outcome"]["steps"] <= written + dropped  # (dropped counts events too)


class _CloseDuringPut:
    """The logger's queue, with a close() (a signal handler's) just before or after a put."""

    def __init__(self, q, rec: Recorder, at_step: int, after: bool) -> None:
        self._q, self._rec, self._at, self._after, self._n = q, rec, at_step, after, 0

    def qsize(self) -> int:
        return self._q.qsize()

    def put_nowait(self, item) -> None:
        self._n += 1
        if self._n == self._at and not self._after:
            self._rec.close({"status": "interrupted"})
        self._q.put_nowait(item)
        if self._n == self._at and self._after:
            self._rec.close({"status": "interrupted"})


@pytest.mark.parametrize("after", [False, True], ids=["before-put", "after-put"])
def test_a_close_that_interrupts_a_write_counts_the_step_in_flight(tmp_path, after):
    # CI under load: SIGTERM landed inside write(); outcome.steps said 40 of 39 written, 0
    # dropped. The step in flight is given and dropped: written <= steps <= written + dropped
    with Recorder(RecorderConfig(root=tmp_path)) as rec:
        rec.open(synthetic_meta())
        assert rec._client is not None
        rec._client.queue = _CloseDuringPut(rec._client.queue, rec, 20, after)  # type: ignore[assignment]
        for s in synthetic_steps(30, seed=1):
            rec.write(s)
        directory = rec.directory
    assert directory is not None
    m = json.loads((directory / "manifest.json").read_text())
    written, dropped = m["stats"]["steps_written"], m["stats"]["steps_dropped"]
    assert m["outcome"]["steps"] == 20 and written in (19, 20)
    assert written <= m["outcome"]["steps"] <= written + dropped
    assert m["stats"]["steps_never_received"] == 0 and m["complete"] is True
