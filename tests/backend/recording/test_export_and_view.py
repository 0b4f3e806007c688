"""``ddpmi export`` round-trips the per-step table; ``ddpmi replay --mode view --save``
re-logs the session on its original timeline."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from rerun.chunk import RrdReader

from app.backend.cli.export import main as export_main
from app.backend.cli.export import read_table
from app.backend.cli.replay import main as replay_main
from app.backend.recording.reader import load_recording
from app.backend.recording.replay_records import step_records


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_export_round_trips_exactly(recorded, tmp_path, fmt):
    out = tmp_path / f"steps.{fmt}"
    assert export_main([str(recorded.directory), "--format", fmt, "--out", str(out)]) == 0
    back = read_table(out)
    pd.testing.assert_frame_equal(back, load_recording(recorded.directory).steps, check_exact=True)
    steps = recorded.steps
    assert back["step"].tolist() == [s.step for s in steps]
    for col, field in (("theta", "theta"), ("dtheta", "dtheta"), ("theta_ref", "theta_ref")):
        got = back[[f"{col}_{i}" for i in range(3)]].to_numpy()
        assert np.array_equal(got, np.stack([getattr(s, field) for s in steps]))
    assert np.array_equal(back["ede"], [s.ede for s in steps])
    assert np.array_equal(back[["J_1_2"]].to_numpy()[:, 0], [s.jacobian[1, 2] for s in steps])
    assert back["phase"].tolist() == [str(s.phase) for s in steps]
    assert back["contact_true"].tolist() == [s.contact_true for s in steps]
    assert back["valid_0"].tolist() == [bool(s.points_valid[0]) for s in steps]


def test_recorded_steps_rebuild_bit_for_bit(recorded):
    rec = load_recording(recorded.directory)
    for got, want in zip(step_records(rec, frames=False), recorded.steps, strict=True):
        for field in (
            "theta",
            "theta_ref",
            "theta_cmd",
            "dtheta",
            "gamma",
            "gamma_d",
            "jacobian",
            "points",
            "true_points",
        ):
            assert np.array_equal(getattr(got, field), getattr(want, field), equal_nan=True)
        assert (got.step, got.phase, got.state, got.ede) == (
            want.step,
            want.phase,
            want.state,
            want.ede,
        )
        assert got.events == want.events
    frame = rec.frame(17)
    assert frame.shape == (240, 320, 3)
    assert np.abs(frame.astype(int) - recorded.steps[17].frame.image).mean() < 6  # JPEG q75


def test_replay_view_saves_an_rrd_on_the_original_timeline(recorded, tmp_path):
    out = tmp_path / "replay.rrd"
    assert replay_main([str(recorded.directory), "--mode", "view", "--save", str(out)]) == 0
    reader = RrdReader(out)
    store = reader.stream(store=reader.recordings()[0]).collect()
    df = store.reader(index="step", contents="/metrics/ede").to_pandas()
    df = df.dropna(subset=["/metrics/ede:Scalars:scalars"]).sort_values("step")
    assert df["step"].tolist() == [s.step for s in recorded.steps]
    assert np.array_equal(
        [v[0] for v in df["/metrics/ede:Scalars:scalars"]], [s.ede for s in recorded.steps]
    )
    t = df["time"].astype("int64").to_numpy() / 1e9
    assert np.allclose(t, [s.wall_time_s for s in recorded.steps], atol=1e-6)
