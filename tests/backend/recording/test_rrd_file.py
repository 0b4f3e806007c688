"""session.rrd opens with Rerun's reader: EDE equals the input, frames are H.264 samples."""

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


def test_rrd_camera_is_an_h264_stream_starting_on_a_keyframe(recorded) -> None:
    reader = RrdReader(recorded.directory / RRD_FILE)
    store = reader.stream(store=reader.recordings()[0]).collect()
    df = store.reader(index="step", contents="/camera/image").to_pandas()
    samples = df.dropna(subset=["/camera/image:VideoStream:sample"]).sort_values("step")
    assert len(samples) == 200
    first = bytes(np.asarray(samples["/camera/image:VideoStream:sample"].iloc[0][0]))
    assert first.startswith(b"\x00\x00\x00\x01") or first.startswith(b"\x00\x00\x01")
    assert bool(samples["/camera/image:VideoStream:is_keyframe"].iloc[0][0])
