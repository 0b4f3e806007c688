"""SIGKILL at random moments of a real simulated session (rendered camera, tracker,
recorder) leaves a readable MCAP holding a prefix of the steps."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from app.backend.recording.reader import load_recording

REPO = Path(__file__).resolve().parents[2]
CHILD = Path(__file__).with_name("sim_session_child.py")


def _run_and_kill(directory: Path, after_steps: int) -> int:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, str(CHILD), str(directory)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    last = -1
    try:
        for line in proc.stdout:
            if line.startswith("step "):
                last = int(line.split()[1])
                if last >= after_steps:
                    break
        assert last >= after_steps, proc.stderr.read()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the session and its logger process, mid-write
        proc.wait(10)
    return last


def test_sigkill_at_random_moments_leaves_a_readable_mcap(tmp_path):
    rng = np.random.default_rng(9)
    for i, after in enumerate(sorted(rng.integers(20, 160, size=3))):
        d = tmp_path / f"kill{i}"
        last = _run_and_kill(d, int(after))
        rec = load_recording(d)
        steps = rec.steps
        assert len(steps) > 0, last  # the child ran on past `last` until the kill landed
        seq = steps["step"].to_numpy()
        assert seq[0] == 0 and np.all(np.diff(seq) > 0)  # in order
        assert np.isfinite(rec.array("theta")).all()  # decoded values, not garbage
