"""Executors for the battery: local worker processes, or a Ray cluster.

Both yield one row per spec as runs finish, under a tqdm progress bar on stderr. A run
that raises is a row with ``error`` (see :func:`app.bench.battery_worker.execute`); a
worker that dies outright (a segfault, the OOM killer) is retried once in a fresh worker
and then reported as ``crashed``; either way the battery goes on.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from app.bench.battery_specs import RunSpec
from app.bench.battery_worker import execute


def crashed_row(spec: RunSpec, why: str) -> dict[str, Any]:
    """The row of a run whose worker died."""
    return {
        "group": spec.group,
        "experiment": spec.experiment,
        "label": spec.label,
        "variant": spec.variant,
        "robot": spec.robot,
        "scene": spec.scene,
        "method": spec.method,
        "seed": spec.seed,
        "goal": spec.goal,
        "render": spec.render,
        "max_steps": spec.max_steps,
        "converged": False,
        "steps": spec.max_steps,
        "final_ede_px": None,
        "error": f"crashed: {why}",
    }


def _bar(total: int, desc: str):
    from app.bench.progress import bar

    return bar(total, desc, "run")


Worker = Callable[[RunSpec], dict]
"""What runs one spec (:func:`execute`; tests pass others). Must be importable by name."""


def run_local(
    specs: Sequence[RunSpec], workers: int, desc: str = "battery", fn: Worker = execute
) -> Iterator[dict]:
    """Run ``specs`` in ``workers`` spawned processes (1: in this process)."""
    bar = _bar(len(specs), desc)
    try:
        if workers <= 1:
            for spec in specs:
                yield fn(spec)
                bar.update(1)
            return
        ctx = multiprocessing.get_context("spawn")
        broken: list[RunSpec] = []
        with cf.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            futures = {pool.submit(fn, spec): spec for spec in specs}
            for fut in cf.as_completed(futures):
                row = _result(fut, futures[fut])
                if row is None:
                    broken.append(futures[fut])  # this run, or one beside it, killed the pool
                    continue
                yield row
                bar.update(1)
        # A dying worker breaks the whole pool: every run in it fails, not just the culprit.
        # Each is retried alone, so a second death is its own.
        for spec in broken:
            with cf.ProcessPoolExecutor(1, mp_context=ctx) as pool:
                row = _result(pool.submit(fn, spec), spec)
            yield row if row is not None else crashed_row(spec, "worker process died twice")
            bar.update(1)
    finally:
        bar.close()


def _result(fut: cf.Future, spec: RunSpec) -> dict | None:
    """The row of a finished run; None when its pool broke (a worker process died)."""
    try:
        return fut.result()
    except cf.process.BrokenProcessPool:
        return None
    except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be pickled
        return crashed_row(spec, f"{type(exc).__name__}: {exc}")


def _init_ray(ray, workers: int, address: str | None, attempts: int = 3) -> None:
    """``ray.init``, retried: on a loaded 2-core machine the local raylet can miss its
    start-up deadline ("Failed to get node info")."""
    for attempt in range(attempts):
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            return
        except Exception:  # noqa: BLE001 - retried, then raised
            ray.shutdown()
            if attempt == attempts - 1:
                raise


def run_ray(
    specs: Sequence[RunSpec],
    workers: int,
    address: str | None,
    desc: str = "battery",
    fn: Worker = execute,
) -> Iterator[dict]:
    """Run ``specs`` as Ray tasks: on the cluster at ``address``, or a local instance with
    ``workers`` CPUs (``address`` None). Needs ``pip install "ray[default]"``."""
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError('--executor ray needs Ray: pip install "ray[default]"') from exc
    started = not ray.is_initialized()
    if started:
        _init_ray(ray, workers, address)
    task = ray.remote(num_cpus=1, max_retries=1)(fn)
    bar = _bar(len(specs), desc + " (ray)")
    try:
        refs = {task.remote(s): s for s in specs}
        waiting = list(refs)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            for ref in done:
                try:
                    row = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - WorkerCrashedError, RayTaskError, ...
                    row = crashed_row(refs[ref], f"{type(exc).__name__}: {exc}"[:500])
                yield row
                bar.update(1)
    finally:
        bar.close()
        if started:
            ray.shutdown()


def stream_specs(
    specs: Sequence[RunSpec],
    executor: str,
    workers: int,
    *,
    address: str | None = None,
    desc: str = "battery",
    fn: Worker = execute,
) -> Iterator[dict]:
    """Rows of ``fn`` over ``specs`` as they finish, with the chosen executor."""
    if executor == "ray":
        return run_ray(specs, workers, address, desc, fn)
    if executor == "local":
        return run_local(specs, workers, desc, fn)
    raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")


def run_specs(
    specs: Sequence[RunSpec],
    executor: str,
    workers: int,
    *,
    address: str | None = None,
    desc: str = "battery",
    fn: Worker = execute,
) -> list[dict]:
    """All rows of ``fn`` over ``specs`` (in completion order) with the chosen executor."""
    return list(stream_specs(specs, executor, workers, address=address, desc=desc, fn=fn))


def known_goals(rows: Sequence[dict]) -> dict[tuple, dict]:
    """Goals already sampled by earlier runs (from their rows), by goal key."""
    out: dict[tuple, dict] = {}
    for r in rows:
        if r.get("error") or r.get("group") == "radius":
            continue
        if r.get("render") and r.get("tracker") == "lk":  # its own target (shares_goal)
            continue
        key = (r["robot"], r["scene"], r["seed"], r.get("goal", "target"))
        if r.get("target_px") is not None or r.get("radius_px") is not None:
            out.setdefault(
                key,
                {
                    "key": key,
                    "target_px": r.get("target_px"),
                    "radius_px": r.get("radius_px"),
                    "error": None,
                },
            )
    return out


def checked_oracle_row(spec: RunSpec, goal: dict) -> dict | None:
    """The row of ``spec`` from the oracle run that checked its goal, when ``spec`` is that
    run (the plain oracle, no overrides, ground truth, on the same target), else None."""
    ran = goal.get("oracle_row")
    if ran is None or spec.method != "oracle" or spec.overrides or spec.render or spec.trace:
        return None
    if spec.variant or spec.goal != "target" or spec.target_px is not None:
        return None
    return {
        **ran,
        "group": spec.group,
        "experiment": spec.experiment,
        "label": spec.label,
        "max_steps": spec.max_steps,
    }


def shares_goal(spec: RunSpec) -> bool:
    """False for a rendered LK run: LK follows the surface under its first pixels, not the
    band centroids the shared goal is drawn for, so its session draws the seed's target for
    those points itself (:meth:`sim.SimWorld.track_surface`; the oracle checks it on them)."""
    return not (spec.render and spec.tracker == "lk")


def with_shared_goals(
    specs: Sequence[RunSpec],
    executor: str,
    workers: int,
    *,
    address: str | None = None,
    known: dict[tuple, dict] | None = None,
) -> tuple[list[RunSpec], list[dict]]:
    """Sample each (robot, scene, seed, goal kind) once and give it to every method's spec.

    Returns the specs still to run and the rows already made: error rows of specs whose goal
    could not be sampled (e.g. no reachable target with contact in a scene) and the plain
    oracle's rows, which the goal check ran (:func:`checked_oracle_row`). ``known`` goals are
    not sampled again.
    """
    from app.bench.battery_worker import goal_key, sample_goal

    goals = dict(known or {})
    need = {}
    for s in specs:
        if not shares_goal(s):
            continue
        if (s.goal == "target" and s.target_px is None) or (
            s.goal == "radius" and s.radius_px is None
        ):
            if goal_key(s) not in goals:
                need.setdefault(goal_key(s), s)
    found = run_specs(
        list(need.values()), executor, workers, address=address, desc="goals", fn=sample_goal
    )
    goals.update({tuple(r["key"]): r for r in found})
    runnable, made = [], []
    for s in specs:
        g = goals.get(goal_key(s)) if shares_goal(s) else None
        if g is not None and not g["error"] and (kept := checked_oracle_row(s, g)) is not None:
            made.append(kept)  # already run: the goal check's oracle run is this row
        elif g is None:
            runnable.append(s)
        elif g["error"]:
            row = crashed_row(s, "")
            row["error"] = f"goal: {g['error']}"
            made.append(row)
        elif s.goal == "target" and s.target_px is None:
            runnable.append(dataclasses.replace(s, target_px=tuple(g["target_px"])))
        elif s.goal == "radius" and s.radius_px is None:
            runnable.append(dataclasses.replace(s, radius_px=g["radius_px"]))
        else:
            runnable.append(s)
    return runnable, made
