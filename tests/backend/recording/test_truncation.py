"""A crash can cut the MCAP at any byte: the reader never fails and keeps a prefix."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from app.backend.recording import msgdefs as md
from app.backend.recording.errors import RecordingDamagedError
from app.backend.recording.mcap_read import scan
from app.backend.recording.reader import load_recording


def test_every_cut_reads_back_a_prefix_of_the_steps(recorded, tmp_path):
    data = (recorded.directory / "session.mcap").read_bytes()
    topic = md.arm_topics("PSM1").measured_js
    cuts = sorted(
        {
            *np.linspace(9, len(data) - 1, 40).astype(int).tolist(),
            *np.random.default_rng(0).integers(9, len(data), 20).tolist(),
        }
    )
    counts = []
    for cut in cuts:
        p = tmp_path / "cut.mcap"
        p.write_bytes(data[:cut])
        sc = scan(p, [topic])
        steps = [m.sequence for m in sc.messages]
        assert steps == list(range(len(steps)))  # a prefix, in order, no gaps
        assert not sc.complete and sc.problem
        # says what happened, in words (EndOfFile carries none), and where
        assert "(EndOfFile: )" not in sc.problem and f"{sc.readable_bytes} bytes" in sc.problem
        assert " is cut: " in sc.problem or " is damaged " in sc.problem, sc.problem
        counts.append(len(steps))
    assert counts == sorted(counts) and counts[-1] >= 150
    assert len(scan(recorded.directory / "session.mcap", [topic]).messages) == 200


def test_truncated_recording_loads_with_its_problem_named(recorded, tmp_path):
    d = tmp_path / "cut"
    shutil.copytree(recorded.directory, d)
    data = (d / "session.mcap").read_bytes()
    (d / "session.mcap").write_bytes(data[: len(data) // 2])
    rec = load_recording(d)
    assert not rec.complete
    assert any("session.mcap is cut: it ends inside a record" in p for p in rec.problems)
    # a complete manifest stays as the clean close wrote it: only an opening one is marked
    assert rec.manifest["cut"] is None
    assert 0 < len(rec.steps) < 200
    assert np.array_equal(
        rec.array("theta"), np.stack([s.theta for s in recorded.steps[: len(rec.steps)]])
    )


def test_a_file_cut_inside_the_header_is_reported_as_damaged(tmp_path):
    p = tmp_path / "session.mcap"
    p.write_bytes(b"\x89MC")
    with pytest.raises(RecordingDamagedError, match="not an MCAP file"):
        scan(p)
