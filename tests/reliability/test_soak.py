"""A short soak (``ddpmi bench soak`` with 40 s of simulated time): rendered tracking and
recording in lockstep; memory must not grow out of bounds. No timing assertions: the rate
figures come from ``ddpmi bench soak --json``."""

from __future__ import annotations

from app.bench.soak import SoakConfig, run


def test_a_short_soak_keeps_memory_bounded_and_keeps_converging():
    res = run(SoakConfig(sim_s=40.0, sample_s=4.0, retarget_s=15.0, method="paper"))
    assert res["steps"] == 600 and res["record"] and res["render"]
    assert res["rss_growth_mb"] < 50.0, res["samples"]  # generous: the hour target is < 50 MB
    assert res["converged"] >= 2 and res["faults"] == 0
    assert res["recording_mb"] > 0.5
    assert len(res["samples"]) == 10
