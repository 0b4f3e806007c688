"""Every sampled target is one the oracle (the true Jacobian under ddpmi's loop) reaches:
the check that the plant and the sampler are right (issue 16). Lockstep, deterministic."""

from __future__ import annotations

import pytest

from app.bench.battery_specs import RunSpec
from app.bench.battery_worker import execute


@pytest.mark.parametrize(
    ("robot", "scene", "seed"),
    [("cm3", "free", 0), ("cm3", "free", 2), ("cm3", "rigid_flat", 1), ("cm3", "air_cushion", 0)],
)
def test_the_oracle_reaches_the_sampled_target(robot, scene, seed):
    spec = RunSpec("main", f"{robot}/{scene}", robot, scene, "oracle", seed, max_steps=600)
    row = execute(spec)
    assert row["error"] is None, row["error"]
    assert row["converged"], f"EDE {row['final_ede_px']:.2f} after {row['steps']} steps"
    assert row["start_px"] is not None and row["target_px"] is None  # sampled in the run
