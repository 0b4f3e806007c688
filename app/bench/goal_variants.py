"""``ddpmi bench beyond --out DIR``: S-shape and mixed goals, 3-D sensor feedback and moving
targets on the simulator, the paper's and our configuration side by side.

Every run is a headless ``ddpmi run`` session (ground-truth features with the scene's pixel
noise, ``--no-render``; the sensors' own noise for ``em``/``fbg``), one per experiment x
robot x method x seed, with goals sampled from the seed (reachable by construction). Writes
``DIR/report.md`` (the report section: tables of convergence steps and tracking errors,
figures ``DIR/*.png``) and ``DIR/results.json`` (one row per run, with decimated traces).

Experiments: ``s_shape`` (cm3, sampled S-shape goals), ``true_s`` (cm3, an S with opposite
curvatures: the single tendon pair cannot make it), ``mixed`` (tip and bend), ``weights``
(the tip of one pose with the radius of another, under three curvature weights), ``sensors`` (camera vs EM
vs FBG feedback), ``noise`` (EM jitter sweep), ``paths`` (a 10 px circle in 15 s, static vs
dynamic Broyden).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import pathlib
import sys
import time
from typing import Any

import numpy as np

from app.backend.cli.args import parse
from app.bench.output import finish_report
from app.interfaces import robots

EXPERIMENTS = ("s_shape", "true_s", "mixed", "weights", "sensors", "noise", "paths")
ROBOTS = tuple(sorted(robots.ROBOTS))  # cm3 first, as in the published tables
METHODS = ("paper", "ddpmi")
EM_NOISE_MM = (0.02, 0.05, 0.1, 0.2)
MIXED_WEIGHTS = (0.5, 2.0, 8.0)


@dataclasses.dataclass(frozen=True)
class GoalVariantsConfig:
    """Options of ``ddpmi bench beyond``."""

    out: pathlib.Path = pathlib.Path("bench-beyond")
    """Output directory (report.md, results.json, figures)."""
    seeds: int = 5
    """Seeds per experiment, robot and method (0 .. seeds-1)."""
    max_steps: int = 1000
    """Control steps per run before giving up."""
    experiments: tuple[str, ...] = EXPERIMENTS
    """Which experiments to run."""
    watchdog: bool = False
    """Keep the console's unreachable-goal watchdog (15 s without 5 % EDE progress pauses the
    run); off by default, as in ``ddpmi bench battery``: every method gets the whole budget."""
    json: bool = False
    """Print one JSON summary line instead of the report path."""


@dataclasses.dataclass(frozen=True)
class Spec:
    """One run: an experiment cell and its ``ddpmi run`` options."""

    experiment: str
    """Experiment name (a table of the report)."""
    variant: str
    """Row label within the experiment (feedback, noise, weight, static/dynamic ...)."""
    run: dict[str, Any]
    """Keyword arguments of :class:`app.backend.session.headless.RunConfig`."""


def specs(cfg: GoalVariantsConfig) -> list[Spec]:
    """Every run of the selected experiments."""
    seeds = range(cfg.seeds)
    out: list[Spec] = []

    def add(exp, variant, **run):
        out.append(Spec(exp, variant, run))

    for m in METHODS:
        for s in seeds:
            if "s_shape" in cfg.experiments:
                add("s_shape", "sampled", robot="cm3", shape="s", radii="random", method=m, seed=s)
            if "true_s" in cfg.experiments and s < 2:
                add(
                    "true_s",
                    "R = (300, -300) px",
                    robot="cm3",
                    shape="s",
                    radii="300,-300",
                    method=m,
                    seed=s,
                )
            for r in ROBOTS:
                if "mixed" in cfg.experiments:
                    add(
                        "mixed",
                        "sampled",
                        robot=r,
                        shape="mixed",
                        target="random",
                        method=m,
                        seed=s,
                    )
                for fb in ("camera", "em", "fbg") if "sensors" in cfg.experiments else ():
                    add("sensors", fb, robot=r, feedback=fb, target="random", method=m, seed=s)
                for dyn in (False, True) if "paths" in cfg.experiments else ():
                    add(
                        "paths",
                        "dynamic" if dyn else "static",
                        robot=r,
                        path="circle",
                        dynamic=dyn,
                        method=m,
                        seed=s,
                    )
    for r in ROBOTS:
        for sigma in EM_NOISE_MM if "noise" in cfg.experiments else ():
            for s in range(min(3, cfg.seeds)):
                add(
                    "noise",
                    f"σ = {sigma:g} mm",
                    robot=r,
                    feedback="em",
                    target="random",
                    sensor_noise_mm=sigma,
                    method="ddpmi",
                    seed=s,
                )
    if "weights" in cfg.experiments:
        for w in MIXED_WEIGHTS:
            add(
                "weights",
                f"w = {w:g}",
                robot="cm3",
                shape="mixed",
                target="inconsistent",
                curvature_weight=w,
                method="ddpmi",
                seed=1,
            )
    return out


def _inconsistent_mixed(run: dict[str, Any]) -> dict[str, Any]:
    """The tip of one reachable pose with the radius of another: no pose has both."""
    import sim
    from sim.reachable import sample_mixed

    with sim.SimWorld("free", robot=run["robot"], seed=run["seed"], render=False) as world:
        u, v, _ = sample_mixed(world, np.random.default_rng([run["seed"], 11]))
        _, _, radius = sample_mixed(world, np.random.default_rng([run["seed"], 12]))
    return {**run, "target": f"{u},{v}", "radius": radius}


def _decimate(xs: list[float], every: int = 5) -> list[float | None]:
    return [None if not math.isfinite(x) else round(float(x), 4) for x in xs[::every]]


def run_one(spec: Spec, max_steps: int, *, watchdog: bool = False) -> dict[str, Any]:
    """Run one spec; returns a results row (``error`` set when the run could not start)."""
    from app.backend.engine import EngineConfig
    from app.backend.session.headless import RunConfig, run_session

    engine_config = None if watchdog else EngineConfig(unreachable_window_s=0.0)

    run = dict(spec.run)
    row: dict[str, Any] = {"experiment": spec.experiment, "variant": spec.variant, **run}
    t0 = time.perf_counter()
    try:
        if run.get("target") == "inconsistent":
            run = _inconsistent_mixed(run)
            row["target"], row["radius"] = run["target"], run["radius"]
        res, recs = run_session(
            RunConfig(render=False, max_steps=max_steps, **run),
            keep_records=True,
            engine_config=engine_config,
        )
    except Exception as exc:  # noqa: BLE001 - one bad run must not end the benchmark
        return {**row, "error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - t0}
    ede = [float(r.ede) for r in recs]
    finite = [e for e in ede if math.isfinite(e)]
    row.update(
        converged=res["converged"],
        steps=res["steps"],
        final_ede=res["final_ede_px"],
        best_ede=min(finite) if finite else None,
        eps=res["eps_px"],
        unit=res["ede_unit"],
        paused=any(r.state.value == "PAUSED" for r in recs),
        ede_trace=_decimate(ede),
        wall_s=round(time.perf_counter() - t0, 2),
    )
    row.update(_extras(spec, res, recs))
    return row


def _extras(spec: Spec, res: dict[str, Any], recs: list) -> dict[str, Any]:
    """Per-experiment measurements beyond the EDE."""
    last = recs[-1] if recs else None
    if last is None:
        return {}
    if spec.experiment in ("mixed", "weights"):
        tip = last.true_points[-1]  # the tip is the last marker band
        return {
            "tip_error_px": float(np.linalg.norm(tip - last.gamma_d[:2])),
            "kappa_error_kpx": float(abs(last.gamma[2] - last.gamma_d[2])),
        }
    if spec.experiment == "true_s":
        return {"final_gamma": [float(x) for x in last.gamma], "goal": list(last.gamma_d)}
    if spec.experiment == "paths":
        path = res["path"] or {}
        events = [(e.step, e.message) for r in recs for e in r.events if e.kind == "path"]
        start = next((k for k, m in events if "following" in m), None)
        end = next((k for k, m in events if m.startswith("path done")), recs[-1].step)
        follow = [] if start is None else [r for r in recs if start < r.step <= end]
        trace = [
            (float(r.t_s), *map(float, r.true_points[-1]), *map(float, r.gamma_d)) for r in follow
        ]
        return {
            "phase": path.get("phase"),
            "tracking": path.get("tracking"),
            "approach_steps": start,
            "trace": trace,
        }
    return {}


def run(cfg: GoalVariantsConfig) -> tuple[pathlib.Path, list[dict[str, Any]]]:
    """Run every spec, write results.json, report.md and the figures; returns the report path."""
    from app.bench.goal_variants_report import write_report
    from app.bench.progress import note, track

    cfg.out.mkdir(parents=True, exist_ok=True)
    rows = []
    todo = specs(cfg)
    for spec in track(todo, "beyond"):
        row = run_one(spec, cfg.max_steps, watchdog=cfg.watchdog)
        rows.append(row)
        state = row.get("error") or ("converged" if row.get("converged") else "not converged")
        note(
            f"{spec.experiment} {spec.variant} {spec.run.get('robot')}"
            f" {spec.run.get('method')} seed {spec.run.get('seed')}: {state}"
            f" ({row.get('steps')} steps, {row.get('wall_s')} s)"
        )
    (cfg.out / "results.json").write_text(json.dumps(rows, indent=1, default=float))
    return write_report(cfg.out, rows, vars_of(cfg)), rows


def vars_of(cfg: GoalVariantsConfig) -> dict[str, Any]:
    """The configuration as JSON-friendly values (stored in the report)."""
    return {
        k: (str(v) if isinstance(v, pathlib.Path) else v)
        for k, v in dataclasses.asdict(cfg).items()
    }


def main(argv: list[str]) -> int:
    """Parse ``argv``, run the benchmark, print where the report is."""
    cfg = parse(GoalVariantsConfig, argv, "ddpmi bench beyond", __doc__)
    unknown = sorted(set(cfg.experiments) - set(EXPERIMENTS))
    if unknown or cfg.seeds < 1 or cfg.max_steps < 1:
        print(
            f"ddpmi bench beyond: experiments must be among {', '.join(EXPERIMENTS)}"
            " and --seeds, --max-steps >= 1",
            file=sys.stderr,
        )
        return 2
    logging.basicConfig(level=logging.ERROR, stream=sys.stderr)
    report, rows = run(cfg)
    return finish_report(report, rows, cfg.json)
