"""session.rrd opens with Rerun's reader: EDE equals the input; frames are the MCAP's JPEGs
(default) or H.264 samples."""

from __future__ import annotations

import numpy as np
import rerun_bindings
from rerun.chunk import RrdReader

from app.backend.recording.manifest import RRD_FILE


def test_rrd_has_footer_blueprint_and_the_ede_series(recorded) -> None:
    path = recorded.directory / RRD_FILE
    assert rerun_bindings.check_for_rrd_footer(str(path))
    reader = RrdReader(path)
    assert reader.blueprints(), "the default blueprint travels with the recording"
    store = reader.stream(store=reader.recordings()[0]).collect()
    df = store.reader(index="step", contents="/metrics/ede").to_pandas()
    df = df.dropna(subset=["/metrics/ede:Scalars:scalars"]).sort_values("step")
    assert df["step"].tolist() == [s.step for s in recorded.steps]
    got = np.array([v[0] for v in df["/metrics/ede:Scalars:scalars"]], dtype=np.float64)
    assert np.array_equal(got, [s.ede for s in recorded.steps])


def test_rrd_camera_frames_are_the_recorded_jpegs(recorded) -> None:
    reader = RrdReader(recorded.directory / RRD_FILE)
    store = reader.stream(store=reader.recordings()[0]).collect()
    df = store.reader(index="step", contents="/camera/image").to_pandas()
    blobs = df.dropna(subset=["/camera/image:EncodedImage:blob"]).sort_values("step")
    assert len(blobs) == 200
    first = bytes(np.asarray(blobs["/camera/image:EncodedImage:blob"].iloc[0][0]))
    from app.backend.recording.reader import load_recording

    assert first == load_recording(recorded.directory).frame_jpeg(0)  # the same bytes


def test_h264_option_logs_a_video_stream_starting_on_a_keyframe(tmp_path) -> None:
    from app.backend.recording.synthetic import synthetic_meta, synthetic_steps
    from app.backend.rerun_log.config import RerunLogConfig
    from app.backend.rerun_log.session_stream import close_session_stream, open_session_stream
    from app.backend.rerun_log.step_logger import StepLogger

    meta, cfg, path = synthetic_meta(), RerunLogConfig(video="h264"), tmp_path / "v.rrd"
    stream = open_session_stream(meta, cfg, rrd_path=path, live_uri=None, name="h264")
    logger = StepLogger(stream, meta, cfg)
    for s in synthetic_steps(30, seed=4):
        logger.log_step(s)
    close_session_stream(stream)
    reader = RrdReader(path)
    df = (
        reader.stream(store=reader.recordings()[0])
        .collect()
        .reader(index="step", contents="/camera/image")
        .to_pandas()
    )
    samples = df.dropna(subset=["/camera/image:VideoStream:sample"]).sort_values("step")
    assert len(samples) == 30
    first = bytes(np.asarray(samples["/camera/image:VideoStream:sample"].iloc[0][0]))
    assert first.startswith(b"\x00\x00\x00\x01") or first.startswith(b"\x00\x00\x01")
    assert bool(samples["/camera/image:VideoStream:is_keyframe"].iloc[0][0])


def _raw_rrd(path, steps: int = 30, seed: int = 4):
    """A session ``.rrd`` as the logger writes it, before compaction."""
    from app.backend.recording.synthetic import synthetic_meta, synthetic_steps
    from app.backend.rerun_log.config import RerunLogConfig
    from app.backend.rerun_log.session_stream import close_session_stream, open_session_stream
    from app.backend.rerun_log.step_logger import StepLogger

    meta, cfg = synthetic_meta(), RerunLogConfig()
    stream = open_session_stream(meta, cfg, rrd_path=path, live_uri=None, name=path.stem)
    logger = StepLogger(stream, meta, cfg)
    for s in synthetic_steps(steps, seed=seed):
        logger.log_step(s)
    close_session_stream(stream)
    return path


def test_optimizing_keeps_every_row_and_the_footer(tmp_path) -> None:
    from app.backend.rerun_log.session_stream import optimize_rrd, rrd_content

    path = _raw_rrd(tmp_path / "s.rrd")
    before = rrd_content(path)
    assert optimize_rrd(path) is None
    assert rrd_content(path) == before and sum(before[0].values()) >= 30
    assert rerun_bindings.check_for_rrd_footer(str(path))


def test_an_optimization_that_loses_data_is_refused(tmp_path, monkeypatch) -> None:
    """``rerun rrd optimize`` exits 0 on input it cannot read (and writes an empty file); and
    a compaction that writes something else must not replace the recording either."""
    from app.backend.rerun_log.cli import rerun_binary
    from app.backend.rerun_log.session_stream import optimize_rrd

    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"garbage\n")  # rerun 0.41: "file too small", exit 0, a 60-byte empty RRD
    problem = optimize_rrd(bad)
    assert problem is not None and "does not read back" in problem
    assert bad.read_bytes() == b"garbage\n"  # left as written
    # the real binary, but run on another (shorter) recording: rc 0, a valid but wrong file
    path, other = _raw_rrd(tmp_path / "s.rrd", 30), _raw_rrd(tmp_path / "other.rrd", 5, seed=9)
    written = path.read_bytes()
    wrapper = tmp_path / "rerun-wrong-input"
    wrapper.write_text(f'#!/bin/sh\nexec "{rerun_binary()}" rrd optimize "{other}" -o "$5"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(wrapper))
    problem = optimize_rrd(path)
    assert problem is not None and "changed the content" in problem
    assert path.read_bytes() == written and not list(tmp_path.glob("*.optimizing"))
