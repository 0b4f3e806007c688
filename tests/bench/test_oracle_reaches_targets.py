"""Every sampled target is one the oracle (the true Jacobian under ddpmi's loop) reaches:
the check that the plant and the sampler are right (issue 16). Lockstep, deterministic."""

from __future__ import annotations

from app.backend.session.headless import random_target
from app.bench.battery_exec import known_goals, with_shared_goals
from app.bench.battery_specs import RunSpec
from sim import SimWorld


def test_a_candidate_the_oracle_cannot_reach_is_replaced_by_one_it_reaches():
    """endowrist5/rigid_convex seed 3: the ramp bent the wrist around the dome with roll
    -0.68 rad; from the start the oracle rolls the other way and stops 12 px short."""
    robot, scene, seed = "endowrist5", "rigid_convex", 3
    with SimWorld(scene, robot, seed=seed, render=False) as world:
        first = random_target(robot, scene, seed, world, check=False)
    spec = RunSpec("main", f"{robot}/{scene}", robot, scene, "oracle", seed)
    runnable, made = with_shared_goals([spec], "local", 1)
    assert runnable == []  # the oracle's row is the run that checked the goal
    (row,) = made
    assert row["error"] is None and row["converged"], row
    assert row["label"] == "oracle" and row["max_steps"] == 1500
    assert tuple(row["target_px"]) != first


def test_the_other_methods_get_the_checked_target_and_the_oracle_is_not_run_twice():
    specs = [
        RunSpec("main", "cm3/free", "cm3", "free", method, 0, max_steps=600)
        for method in ("oracle", "ddpmi")
    ]
    runnable, made = with_shared_goals(specs, "local", 1)
    assert [s.method for s in runnable] == ["ddpmi"]
    assert [r["method"] for r in made] == ["oracle"] and made[0]["converged"]
    assert runnable[0].target_px == tuple(made[0]["target_px"])


def test_a_rendered_lk_run_draws_its_own_target_and_never_lends_it():
    # LK follows the surface under its first pixels, not the band centroid the shared goal
    # is drawn for: its session draws (and checks) the seed's target for those points
    lk = RunSpec("rendered", "cm3/free", "cm3", "free", "ddpmi", 0, render=True, tracker="lk")
    runnable, made = with_shared_goals([lk], "local", 1)
    assert made == [] and runnable == [lk] and runnable[0].target_px is None
    row = {"robot": "cm3", "scene": "free", "seed": 0, "goal": "target", "error": None}
    rows = [{**row, "render": True, "tracker": "lk", "target_px": [1.0, 2.0]}]
    assert known_goals(rows) == {}
    rows.append({**row, "render": False, "tracker": "none", "target_px": [3.0, 4.0]})
    assert known_goals(rows)[("cm3", "free", 0, "target")]["target_px"] == [3.0, 4.0]
