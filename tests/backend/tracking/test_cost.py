"""track_cost_ms and the cost report run on real trackers (figures are printed, not asserted)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.backend.tracking import ColorMarker, MarkerTracker, cost_report, track_cost_ms
from app.backend.tracking.synthetic import MARKER_RGB


def test_track_cost_ms_measures_frames_and_arrays():
    frames = cost_report.moving_band_frames(320, 240, 5)
    tracker = MarkerTracker([ColorMarker.from_rgb(k, v) for k, v in MARKER_RGB.items()])
    cost = track_cost_ms(tracker, frames + [f.image for f in frames])
    assert np.isfinite(cost) and cost > 0
    with pytest.raises(ValueError, match="at least one frame"):
        track_cost_ms(tracker, [])


def test_cost_report_prints_one_json_object(capsys):
    assert cost_report.main(["--frames", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["marker_ms"]) == {"320x240", "640x480"} and out["frames"] == 3
    assert out["ok_fraction"]["320x240"]["marker"] == 1.0
