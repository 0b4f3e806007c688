"""Replay data from a real recording (Recorder -> MCAP -> load_replay) and the play cursor."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.backend.recording import Recorder, RecorderConfig
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps
from app.ui.replay import ReplayCursor, load_replay


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    steps = list(synthetic_steps(60, seed=4))
    with Recorder(RecorderConfig(root=root, viewer=None, rrd=False, lossless=True)) as rec:
        rec.open(synthetic_meta())
        for s in steps:
            rec.write(s)
        rec.close({"status": "done"})
        directory = rec.directory
    return directory, steps


def test_replay_data_holds_the_recorded_steps_frames_and_goal(recording):
    directory, steps = recording
    data = load_replay(directory)
    assert data.length == len(steps) and data.name == directory.name
    np.testing.assert_allclose(data.t, [s.t_s - steps[0].t_s for s in steps])
    np.testing.assert_allclose(data.ede, [s.ede for s in steps])
    assert len(data.frames) == len(steps) and data.resolution == (320, 240)
    k = 17
    np.testing.assert_array_equal(data.valid[k], steps[k].points_valid)
    ok = steps[k].points_valid
    np.testing.assert_allclose(data.points[k][ok], steps[k].points[ok])
    frame = data.frame_at(k)
    assert frame.shape == (240, 320, 3)
    assert np.abs(frame.astype(int) - steps[k].frame.image.astype(int)).mean() < 6  # JPEG
    ov = data.overlay_at(k)
    assert (
        ov.target == (200.0, 80.0)
        and ov.trace.shape == (k + 1, 2)
        and "step 17" in ov.caption
        and "REPLAY" in ov.caption
    )
    assert [e.kind for e in data.events_until(len(steps) - 1, 10)] == ["goal", "params"]
    assert [e.kind for e in data.events_until(5, 10)] == ["goal"]


def test_a_missing_recording_gives_a_clear_error(tmp_path):
    with pytest.raises(Exception, match="does not exist|missing"):
        load_replay(tmp_path / "nope")


def test_cursor_plays_in_session_time_pauses_and_scrubs():
    cur = ReplayCursor(np.arange(10) * 0.1)
    assert not cur.advance(1.0)  # paused: nothing moves
    cur.play()
    assert cur.advance(0.25) and cur.index == 2
    cur.speed = 2.0
    cur.advance(0.2)
    assert cur.index == 6
    cur.pause()
    assert not cur.advance(5.0) and cur.index == 6
    assert cur.seek(42) == 9 and cur.seek(-3) == 0
    cur.play()
    cur.advance(10.0)
    assert cur.index == 9 and not cur.playing  # stops at the end
    cur.play()
    assert cur.index == 0 and cur.playing  # play at the end restarts


def test_a_replayed_mixed_goal_shows_its_tip_target_and_fitted_arc(recording):
    directory, steps = recording
    data = load_replay(directory)
    m, t = data.points.shape[1], data.length
    assert m >= 3
    mixed = dataclasses.replace(
        data,
        goal_kind=["mixed"] * t,
        gamma_d=np.tile([150.0, 100.0, 3.3], (t, 1)),
        roles={"mixed": (m - 1, 0, m // 2, m - 1)},
    )
    k = int(np.argmax(data.valid.all(axis=1)))
    ov = mixed.overlay_at(k)
    assert ov.target == (150.0, 100.0) and len(ov.arcs) == 1
    ends = ov.arcs[0][[0, -1]]
    np.testing.assert_allclose(ends, data.points[k][[0, m - 1]], atol=0.01)
    assert data.overlay_at(k).arcs == ()  # a target goal has no arcs
