"""Executors: a run that raises or kills its worker is reported and the battery goes on."""

from __future__ import annotations

import pytest

from app.bench.battery_exec import run_local, run_specs
from app.bench.battery_specs import RunSpec
from app.bench.battery_worker import execute
from tests.bench.crashy_worker import die_on_seed_1


def _spec(seed=0, scene="free", steps=5):
    return RunSpec(
        "main", f"endowrist5/{scene}", "endowrist5", scene, "paper", seed, max_steps=steps
    )


def test_execute_reports_a_bad_scene_and_runs_a_good_one():
    bad = execute(_spec(scene="no_such_scene"))
    assert bad["error"] and "no_such_scene" in bad["error"] and bad["converged"] is False
    good = execute(_spec(steps=5))
    assert good["error"] is None and good["steps"] == 5 and good["method"] == "paper"


def test_a_dead_worker_is_retried_then_reported_as_crashed():
    specs = [_spec(seed=s) for s in range(4)]
    rows = {r["seed"]: r for r in run_local(specs, 2, fn=die_on_seed_1)}
    assert set(rows) == {0, 1, 2, 3}
    assert rows[1]["error"].startswith("crashed") and rows[1]["converged"] is False
    assert all(rows[s]["error"] is None for s in (0, 2, 3))


def test_ray_executor_on_a_local_instance():
    pytest.importorskip("ray")
    specs = [_spec(seed=0), _spec(seed=2), _spec(seed=0, scene="no_such_scene")]
    rows = run_specs(specs, "ray", 2)
    assert len(rows) == 3
    errors = [r for r in rows if r["error"]]
    assert len(errors) == 1 and "no_such_scene" in errors[0]["error"]


def test_unknown_executor_is_refused():
    with pytest.raises(ValueError, match="executor"):
        run_specs([], "slurm", 2)
