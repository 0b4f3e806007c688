"""A recording made from an OpenCV source (a video file, LK on given points) replays, and its
MCAP holds the camera images and the picked points."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from app.backend.recording.reader import load_recording

POINTS = "100,120;160,120;220,120"


def ddpmi(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp("video_rec")
    rng = np.random.default_rng(4)
    base = cv2.GaussianBlur((rng.random((240, 400)) * 255).astype(np.uint8), (5, 5), 1.5)
    clip = folder / "plate.mp4"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (320, 240))
    for k in range(30):
        writer.write(cv2.cvtColor(base[:, 40 - k : 360 - k], cv2.COLOR_GRAY2BGR))
    writer.release()
    out = folder / "session"
    p = ddpmi(
        "run",
        "--camera",
        f"opencv:{clip}",
        "--points",
        POINTS,
        "--target",
        "150,100",
        "--max-steps",
        "25",
        "--record",
        str(out),
        "--json",
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["recording"] == str(out)
    return out


def test_the_mcap_holds_images_and_picked_points(recording):
    rec = load_recording(recording)
    assert rec.complete, rec.problems
    assert sum(1 for _ in rec.iter_frames()) > 10
    config = rec.meta.config
    assert config["camera"].startswith("opencv:") and config["tracker"] == "lk"
    picked = [[float(x) for x in p.split(",")] for p in POINTS.split(";")]
    assert config["picked_points"] == picked
    assert rec.meta.marker_names == ("p1", "p2", "p3")


@pytest.mark.parametrize("mode", ["recompute", "rerun-sim", "view"])
def test_it_replays(recording, mode, tmp_path):
    extra = ["--save", str(tmp_path / "view.rrd")] if mode == "view" else []
    p = ddpmi("replay", str(recording), "--mode", mode, *extra)
    assert p.returncode == 0, p.stdout + p.stderr
