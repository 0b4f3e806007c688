"""The live viewer: the web viewer is served, and a real Rerun client connected to the gRPC
port receives the session (EDE equal to the input: every step), thinned (fewer camera frames
than the session's ``.rrd``, which keeps them all)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import httpx
import numpy as np
from rerun.chunk import RrdReader

from app.backend.recording.config import RecorderConfig
from app.backend.recording.manifest import RRD_FILE
from app.backend.recording.recorder import Recorder
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps
from app.backend.rerun_log.config import ViewerConfig

RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or "rerun"


def _rows(path: Path, entity: str, column: str) -> list:
    """The session's values of ``entity``'s ``column`` in step order ([] while being written)."""
    try:
        with warnings.catch_warnings():  # "no footer": the client is still writing it
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
        recs = [r for r in reader.recordings() if r.recording_id != "ddpmi-live-server"]
        if not recs:
            return []
        df = reader.stream(store=recs[0]).collect().reader(index="step", contents=entity)
        df = df.to_pandas()
    except Exception:  # still being written
        return []
    col = f"{entity}:{column}"
    if col not in df:
        return []
    return list(df.dropna(subset=[col]).sort_values("step")[col])


def _ede_rows(path: Path) -> list[float]:
    return [v[0] for v in _rows(path, "/metrics/ede", "Scalars:scalars")]


def test_live_viewer_serves_the_page_and_streams_the_session(tmp_path, free_port):
    web, grpc = free_port(), free_port()
    viewer = ViewerConfig(web_port=web, grpc_port=grpc)
    cfg = RecorderConfig(root=tmp_path, viewer=viewer, lossless=True)  # every frame in the rrd
    steps = list(synthetic_steps(50, seed=2))
    with Recorder(cfg) as rec:
        rec.start()
        assert (
            rec.viewer_url == f"http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy"
        )
        page = httpx.get(f"http://127.0.0.1:{web}/", timeout=10)
        assert page.status_code == 200 and "rerun" in page.text.lower()
        rec.open(synthetic_meta())
        for s in steps:
            rec.write(s)
        manifest = rec.close({"status": "live"})
        session_rrd = rec.directory / RRD_FILE
        out = tmp_path / "client.rrd"
        client = subprocess.Popen(
            [
                RERUN,
                "--port",
                str(free_port()),
                "--save",
                str(out),
                f"rerun+http://127.0.0.1:{grpc}/proxy",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env={**os.environ, "RERUN_ANALYTICS": "0"},
        )
        try:
            deadline = time.monotonic() + 60
            while len(_ede_rows(out)) < 50 and time.monotonic() < deadline:
                assert client.poll() is None, "the Rerun client exited early"
                time.sleep(0.3)
        finally:
            rec.shutdown()  # the server goes away: the client finishes its file
            client.wait(30)
    assert np.array_equal(_ede_rows(out), [s.ede for s in steps])
    recorded = len(_rows(session_rrd, "/camera/image", "EncodedImage:blob"))
    live = len(_rows(out, "/camera/image", "EncodedImage:blob"))
    assert recorded == len(steps) and 0 < live < recorded
    assert manifest is not None and manifest["stats"]["live_frames_sent"] == live
