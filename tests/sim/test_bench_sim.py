"""``ddpmi bench sim`` pieces produce their figures (no timing is asserted)."""

from __future__ import annotations

import json

import numpy as np

from app.bench import sim as bench


def test_bench_pieces_report_numbers():
    assert bench.physics_rtf("free", "endowrist5", 0.3, seed=0) > 0
    render, track = bench.render_and_track((320, 240), frames=3, seed=0)
    assert set(render) == {"min", "median", "cpu_median"} and {
        "min",
        "median",
        "first_acquire",
    } <= set(track)
    assert min(bench.closed_loop_rate("endowrist5", steps=8, rendered=True, seed=0)) > 0
    r = bench.demo("rigid_flat", "endowrist5", seed=1, max_steps=40)
    assert set(r) == {"reached", "steps", "ede_px", "start_distance_px", "contact_on_the_way"}
    json.dumps(r)
    assert np.isfinite(r["ede_px"]) and r["start_distance_px"] >= 20.0
