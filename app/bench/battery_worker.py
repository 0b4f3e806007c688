"""Run one :class:`~app.bench.battery_specs.RunSpec` in the current process (any executor).

:func:`execute` never raises: a run that fails (bad scene, no reachable target, a bug) is
returned as a row with ``error`` set, so the battery goes on. The row is the ``ddpmi run``
JSON plus the battery's keys (``group``, ``experiment``, ``label``, ``variant``, ``render``,
``max_steps``, ``error``, ``start_px``: the tip where a target run started); traced runs also carry ``trace`` (per-step EDE, YMM, phase, the
tip or curvature points, the true contact flag) and ``frame`` (the first camera image).
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from typing import Any

import numpy as np

from app.bench.battery_specs import RunSpec


def controller_config(spec: RunSpec, n_joints: int):
    """``method_config(spec.method)`` with the spec's overrides (``j0.<field>`` for Ĵ(0))."""
    from app.backend.session.presets import method_config

    cfg = method_config(spec.method, spec.robot, n_joints)
    top = {k: v for k, v in spec.overrides if not k.startswith("j0.")}
    j0 = {k[3:]: v for k, v in spec.overrides if k.startswith("j0.")}
    if j0:
        fields = {**dataclasses.asdict(cfg.j0), **j0}
        if fields.get("matrix") is not None:
            fields["matrix"] = tuple(tuple(r) for r in fields["matrix"])
        if fields.get("probe_delta") is not None:
            fields["probe_delta"] = tuple(fields["probe_delta"])
        top["j0"] = type(cfg.j0)(**fields)
    return dataclasses.replace(cfg, **top)


def _world(spec: RunSpec, render: bool):
    from sim import SimWorld

    return SimWorld(spec.scene, robot=spec.robot, seed=spec.seed, render=render)


def _radius(spec: RunSpec) -> float:
    if spec.radius_px is not None:
        return float(spec.radius_px)
    world = _world(spec, render=False)
    try:  # the same stream ddpmi run uses for a sampled target
        return float(world.sample_radius(np.random.default_rng([spec.seed, 11])))
    finally:
        world.close()


def sample_goal(spec: RunSpec) -> dict[str, Any]:
    """The goal ``ddpmi run --seed S`` would sample for ``spec`` (``--target random``, or a
    radius), computed once so that every method shares it. Never raises."""
    row: dict[str, Any] = {
        "key": goal_key(spec),
        "target_px": None,
        "radius_px": None,
        "error": None,
        "oracle_row": None,
    }
    try:
        from app.backend.session.headless import random_target
        from app.backend.session.reachable_goal import TargetCheck

        def reaches(uv: tuple[float, float]) -> bool:
            """The oracle's own battery run on the candidate (kept as its row when reached:
            within the check's budget it is the run the battery's budget would make)."""
            check = dataclasses.replace(
                spec,
                method="oracle",
                variant="",
                overrides=(),
                render=False,
                target_px=uv,
                max_steps=TargetCheck().max_steps,
                trace=False,
            )
            ran = execute(check)
            if ran.get("converged") and ran.get("error") is None:
                row["oracle_row"] = ran
                return True
            return False

        rng = np.random.default_rng([spec.seed, 11])  # the stream headless.run_session uses
        world = _world(spec, render=False)
        try:
            if spec.goal == "radius":
                row["radius_px"] = float(world.sample_radius(rng))
            else:  # the same oracle-checked draw as ``ddpmi run --target random``
                row["target_px"] = random_target(
                    spec.robot, spec.scene, spec.seed, world, reaches=reaches
                )
        finally:
            world.close()
    except Exception as exc:  # noqa: BLE001 - reported on every run that needed this goal
        row["error"] = f"{type(exc).__name__}: {exc}"
    return row


def goal_key(spec: RunSpec) -> tuple[str, str, int, str]:
    """What a sampled goal depends on: robot, scene, seed and goal kind."""
    return (spec.robot, spec.scene, spec.seed, spec.goal)


def _first_frame(spec: RunSpec) -> tuple[np.ndarray | None, list[int]]:
    """The first camera image of this seed's world and the goal's marker indices."""
    world = _world(spec, render=True)
    try:
        role = "curvature" if spec.goal == "radius" else "tip"
        idx = list(world.feature_indices(role))
        image, _ = world.camera.render_rgb()
        return np.asarray(image), idx
    except Exception:  # noqa: BLE001 - a figure without a background is still a figure
        return None, []
    finally:
        world.close()


def _trace(records, idx: list[int]) -> dict[str, Any]:
    def pts(r):
        p = r.true_points if r.true_points is not None else r.points
        return np.asarray(p)[idx].tolist() if idx else []

    return {
        "step": [int(r.step) for r in records],
        "ede": [float(r.ede) for r in records],
        "ymm": [float(r.ymm) for r in records],
        "phase": [r.phase.value for r in records],
        "contact": [bool(r.contact_true) for r in records],
        "points": [pts(r) for r in records],
        "gamma_d": [float(x) for x in records[-1].gamma_d] if records else [],
        "status": [r.controller_status for r in records],
    }


def benchmark_engine_config() -> None:
    """Make ``run_session`` in this process build its engine without the unreachable-goal
    watchdog (``EngineConfig.unreachable_window_s = 0``).

    The watchdog (no 5 % EDE progress for 15 s: hold, PAUSED) is the console's policy for an
    operator; the battery measures the controllers over the whole step budget instead, as
    the paper's long singularity phases (> 400 steps) need. Every other engine default
    (jump and latency holds, tracking timeouts) stays. ``run_session`` takes no engine
    config, so the battery wraps the name it calls.
    """
    import functools

    from app.backend.engine.config import EngineConfig
    from app.backend.session import headless

    if not isinstance(headless.EngineConfig, functools.partial):
        headless.EngineConfig = functools.partial(EngineConfig, unreachable_window_s=0.0)


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run ``spec``; returns its row (never raises)."""
    from app.backend.session.headless import RunConfig, run_session

    benchmark_engine_config()

    t0 = time.perf_counter()
    row: dict[str, Any] = {
        "group": spec.group,
        "experiment": spec.experiment,
        "label": spec.label,
        "variant": spec.variant,
        "render": spec.render,
        "tracker": spec.tracker if spec.render else "none",
        "max_steps": spec.max_steps,
        "robot": spec.robot,
        "scene": spec.scene,
        "method": spec.method,
        "seed": spec.seed,
        "goal": spec.goal,
        "overrides": [list(o) for o in spec.overrides],
        "error": None,
    }
    try:
        if spec.goal == "radius":
            goal: dict[str, Any] = {"radius": _radius(spec)}
        elif spec.target_px is not None:
            goal = {"target": f"{spec.target_px[0]!r},{spec.target_px[1]!r}"}
        else:
            goal = {"target": "random"}
        cfg = RunConfig(
            robot=spec.robot,
            scene=spec.scene,
            method=spec.method,
            seed=spec.seed,
            max_steps=spec.max_steps,
            render=spec.render,
            tracker="lk" if spec.render and spec.tracker == "lk" else "auto",
            **goal,
        )  # type: ignore[arg-type]
        n = 3  # both robots have three controlled inputs (sim.actuation.input_spec)
        first: list = []  # the first record: where the tip started (Γ of a tip target)

        def keep_first(rec) -> None:
            if not first:
                first.append(rec)

        result, records = run_session(
            cfg,
            keep_records=spec.trace,
            on_step=keep_first,
            controller_config=controller_config(spec, n),
        )
        row.update(result)
        if spec.goal == "target" and first and len(first[0].gamma) == 2:
            row["start_px"] = [float(x) for x in first[0].gamma]
        row["radius_px"] = goal.get("radius")
        row["target_px"] = list(spec.target_px) if spec.target_px else None
        if spec.goal == "target" and spec.target_px is None and first:  # the session drew it
            row["target_px"] = [float(x) for x in first[0].gamma_d]
        if spec.trace and records:
            frame, idx = _first_frame(spec)
            row["trace"] = _trace(records, idx)
            row["frame"] = frame
    except Exception as exc:  # noqa: BLE001 - a crashed run is reported, the battery goes on
        row.update(
            converged=False,
            steps=spec.max_steps,
            final_ede_px=None,
            error=f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=6),
        )
    row["method"], row["label"] = spec.method, spec.label
    row["battery_wall_s"] = round(time.perf_counter() - t0, 3)
    return row
