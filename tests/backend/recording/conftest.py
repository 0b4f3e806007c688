"""Shared fixtures: one synthetic 200-step session with frames, recorded once."""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from app.backend.engine.telemetry import StepRecord
from app.backend.recording.config import RecorderConfig
from app.backend.recording.meta import SessionMeta
from app.backend.recording.recorder import Recorder
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps

REPO = Path(__file__).resolve().parents[3]
CHILD = Path(__file__).with_name("session_child.py")


@dataclasses.dataclass(frozen=True)
class Recorded:
    directory: Path
    meta: SessionMeta
    steps: list[StepRecord]
    manifest: dict


@pytest.fixture(scope="session")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    """200 synthetic steps with 320x240 frames, recorded losslessly (no drops)."""
    root = tmp_path_factory.mktemp("recordings")
    meta = synthetic_meta()
    steps = list(synthetic_steps(200, seed=3))
    # lossless: no drops; a short flush interval gives many chunks for the truncation tests
    with Recorder(RecorderConfig(root=root, lossless=True, flush_interval_s=0.1)) as rec:
        rec.open(meta)
        for s in steps:
            rec.write(s)
        manifest = rec.close({"status": "test", "converged": False})
        directory = rec.directory
    assert directory is not None and manifest is not None
    return Recorded(directory, meta, steps, manifest)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def free_port() -> Callable[[], int]:
    """A function returning a currently free TCP port on 127.0.0.1."""
    return _free_port


@pytest.fixture
def start_child() -> Iterator[Callable[..., subprocess.Popen]]:
    """Run ``session_child.py DIR ARGS`` in its own process group (stdout: step numbers);
    whatever is still running at the end of the test is killed."""
    procs: list[subprocess.Popen] = []

    def start(directory: Path, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        p = subprocess.Popen(
            [sys.executable, str(CHILD), str(directory), *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            cwd=REPO,
        )
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(10)
