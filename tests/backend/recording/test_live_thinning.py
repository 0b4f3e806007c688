"""The live viewer's stream is thinned (camera frames at ``image_hz``, overlays with their
frame), while the ``.rrd``'s logger keeps every step and frame; both carry every scalar."""

from __future__ import annotations

from pathlib import Path

from app.backend.recording.synthetic import synthetic_meta, synthetic_steps
from app.backend.rerun_log.config import LiveStreamConfig, RerunLogConfig
from app.backend.rerun_log.session_stream import (
    close_session_stream,
    open_session_stream,
    rrd_content,
)
from app.backend.rerun_log.step_logger import StepLogger


def _log(path: Path, live: LiveStreamConfig | None, steps: list) -> dict[str, int]:
    meta, cfg = synthetic_meta(), RerunLogConfig()
    stream = open_session_stream(meta, cfg, rrd_path=path, live_uri=None, name=path.stem)
    logger = StepLogger(stream, meta, cfg, live=live)
    for s in steps:
        logger.log_step(s)
    close_session_stream(stream)
    return rrd_content(path)[0]


def test_live_stream_sends_frames_at_image_hz_and_every_scalar(tmp_path) -> None:
    steps = list(synthetic_steps(100, seed=5, dt_s=0.04, t0_wall=1000.0))  # 25 Hz, 4 s
    full = _log(tmp_path / "full.rrd", None, steps)
    live = _log(tmp_path / "live.rrd", LiveStreamConfig(image_hz=2.0), steps)
    assert full["/camera/image"] == 100
    # a frame whenever 1/2 s has passed since the last one sent: steps 0, 13, 26, ...
    expected = len(range(0, 100, 13))
    assert live["/camera/image"] == expected
    assert live["/camera/image/features"] <= expected < full["/camera/image/features"]
    for entity in ("/metrics/ede", "/metrics/ymm", "/joints/theta", "/jacobian/J"):
        assert live[entity] == full[entity] == 100, entity


def test_no_frames_live_with_image_hz_zero_and_no_trace_when_off(tmp_path) -> None:
    steps = list(synthetic_steps(30, seed=6, t0_wall=1000.0))
    live = _log(tmp_path / "live.rrd", LiveStreamConfig(image_hz=0.0, trace=False), steps)
    assert "/camera/image" not in live and "/camera/image/trace" not in live
    assert live["/metrics/ede"] == 30
