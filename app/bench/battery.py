"""``ddpmi bench battery``: the paper's experiments x methods x seeds, the parameter studies,
and a report (``report.md``, PNG figures, ``results.json``) in ``--out``.

Runs are headless lockstep sessions (:func:`app.backend.session.headless.run_session`) with the
simulator's ground-truth feature points plus the scene's pixel noise (``--no-render``)
for the bulk, and a small rendered subset through the camera and the marker tracker.
Each seed draws its own camera perturbation and a reachable target. Runs go to parallel
worker processes (``--executor local``) or to a Ray cluster (``--executor ray``); a run
that crashes is reported as such and the battery goes on.

Phases: (1) the Ĵ(0) study; (2) the β study with phase 1's best Ĵ(0) scale, the main
experiments, the candidates for ``ddpmi``, the radius study and the rendered subset, in
seed order (an interrupted battery then has fewer seeds everywhere rather than missing
experiments; ``--resume`` runs the rest).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib
import sys
import time
from typing import Literal

from app.backend.cli.args import parse
from app.bench import battery_specs as bs
from app.bench.battery_exec import known_goals, stream_specs, with_shared_goals
from app.bench.battery_store import RowStore, spec_key
from app.bench.output import finish_report
from app.interfaces.robots import ROBOTS


@dataclasses.dataclass(frozen=True)
class BatteryConfig:
    """Options of ``ddpmi bench battery``."""

    quick: bool = False
    """A smoke-test battery: endowrist5 in free space and on the rigid plate, cm3 in free space
    and shape control, one seed, short studies, 600-step budget (a few minutes on 2 cores)."""
    seeds: int = 3
    """Seeds per experiment and method (each: a camera perturbation and a target)."""
    study_seeds: int | None = None
    """Seeds of the parameter studies and the candidates; None: min(seeds, 3)."""
    oracle_seeds: int | None = 5
    """Seeds of the oracle in the main experiments (its finite-difference Jacobian costs
    ~50 steps' worth per step); None: all seeds."""
    executor: Literal["local", "ray"] = "local"
    """``local``: worker processes on this machine; ``ray``: Ray tasks."""
    ray_address: str | None = None
    """Ray cluster to join (``auto``, ``ray://host:10001``); None: start a local instance."""
    workers: int = 2
    """Parallel runs (local processes, or CPUs of a local Ray instance)."""
    out: pathlib.Path = pathlib.Path("bench-report")
    """Directory for report.md, the PNG figures and results.json."""
    methods: tuple[str, ...] = ("paper", "ddpmi", "yip2014", "oracle", "pmd")
    """Methods of the main experiments."""
    robots: tuple[str, ...] = ROBOTS
    """Robots of the main experiments."""
    scenes: tuple[str, ...] | None = None
    """Scenes of the main experiments; None: all eight (free and rigid_flat with ``--quick``)."""
    max_steps: int = 1500
    """Step budget of one run (success = EDE <= ε within it)."""
    rendered_seeds: int = 2
    """Seeds of the rendered subset (0: none)."""
    candidates: bool = True
    """Also run the candidate defaults for ``ddpmi`` (without lag compensation, without the
    declared backlash, one probe settle call, a 30-step stall window, damping, J0 x100)."""
    resume: bool = False
    """Keep the runs already logged in ``--out`` (rows.jsonl) and run only the rest."""
    report_only: bool = False
    """Run nothing: rewrite the report from the runs logged in ``--out``."""
    json: bool = False
    """Print a JSON summary on stdout (otherwise the path of the report)."""


def plan(cfg: BatteryConfig) -> list[bs.RunSpec]:
    """Every run but the β study (which needs the J0 study's result)."""
    methods = bs.check_methods(cfg.methods)
    if cfg.quick:
        scenes = cfg.scenes or bs.QUICK_SCENES
        short = min(cfg.max_steps, bs.QUICK_MAX_STEPS)
        # endowrist5 in every quick scene; cm3 in free space only (its contact-target
        # sampling is the slowest part of a small battery)
        specs = []
        for robot in cfg.robots:
            sc = scenes if robot == "endowrist5" else tuple(x for x in scenes if x == "free")
            specs += bs.main_specs((robot,), sc or scenes[:1], methods, 1, max_steps=short)
        specs += [s for s in bs.j0_specs(1, max_steps=short) if s.variant in ("J0 x1", "J0 x100")]
        specs += [s for s in bs.radius_specs(1, max_steps=short) if s.method == "ddpmi"][:2]
        return specs
    scenes = cfg.scenes or bs.SCENES
    ss = _study_seeds(cfg)
    specs = bs.main_specs(
        cfg.robots,
        scenes,
        methods,
        cfg.seeds,
        max_steps=cfg.max_steps,
        oracle_seeds=cfg.oracle_seeds,
    )
    specs += bs.j0_specs(ss, max_steps=cfg.max_steps)
    specs += bs.radius_specs(ss, max_steps=cfg.max_steps)
    if cfg.candidates:
        specs += bs.candidate_specs(cfg.robots, scenes, ss, max_steps=cfg.max_steps)
    if cfg.rendered_seeds > 0:
        specs += bs.rendered_specs(cfg.robots, cfg.rendered_seeds, max_steps=cfg.max_steps)
    return specs


def _study_seeds(cfg: BatteryConfig) -> int:
    return cfg.study_seeds if cfg.study_seeds is not None else min(cfg.seeds, 3)


def _machine() -> str:
    from app.bench.step import _machine as machine

    return machine()


def run(cfg: BatteryConfig, argv: list[str]) -> tuple[pathlib.Path, list[dict]]:
    """Run the battery and write the report; returns (report path, rows)."""
    from app.bench.report import write_report
    from app.bench.report.stats import best_j0_scale

    t0 = time.perf_counter()
    ex = {"executor": cfg.executor, "workers": cfg.workers, "address": cfg.ray_address}
    store = RowStore(cfg.out, resume=cfg.resume or cfg.report_only)

    def execute(specs: list[bs.RunSpec], desc: str) -> None:
        specs = [s for s in specs if spec_key(s) not in store.done]
        if cfg.report_only or not specs:
            return
        specs, made = with_shared_goals(specs, **ex, known=known_goals(store.rows))
        for row in made:
            store.append(row)
        for row in stream_specs(sorted(specs, key=lambda s: s.seed), desc=desc, **ex):
            store.append(row)

    planned = plan(cfg)
    execute([s for s in planned if s.group == "j0"], "J0 study")
    best = best_j0_scale(store.rows)
    ss = 1 if cfg.quick else _study_seeds(cfg)
    steps = min(cfg.max_steps, bs.QUICK_MAX_STEPS) if cfg.quick else cfg.max_steps
    beta = bs.beta_specs(best, ss, max_steps=steps)
    if cfg.quick:
        beta = [s for s in beta if s.variant in ("beta 0.5", "beta 1")]
    execute(beta + [s for s in planned if s.group != "j0"], "battery")
    rows = store.load()
    elapsed = cfg.out / "elapsed_s.txt"  # summed over --resume invocations
    before = float(elapsed.read_text()) if store.rows and elapsed.exists() else 0.0
    wall = before + (0.0 if cfg.report_only else time.perf_counter() - t0)
    elapsed.write_text(f"{wall:.1f}\n")
    meta = {
        "command": "ddpmi bench battery " + " ".join(argv),
        "machine": _machine(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "wall_s": round(wall, 1),
        "executor": cfg.executor,
        "workers": cfg.workers,
        "max_steps": min(cfg.max_steps, bs.QUICK_MAX_STEPS) if cfg.quick else cfg.max_steps,
        "best_j0_scale": best,
        "planned_runs": len(planned) + len(beta),
        "render_note": "Main experiments, studies and candidates ran with `--no-render` "
        "(ground-truth marker pixels + the scene's Gaussian pixel noise); the rendered subset "
        "closes the loop through the MuJoCo camera and the HSV marker tracker (`<method>+lk`: "
        "Lucas-Kanade on the bare-metal instrument, started from the true points, each with "
        "its seed's target drawn and oracle-checked for the surface under those points; "
        "docs/cameras.md). Runs use the "
        "engine defaults of `ddpmi run` except the console's unreachable-goal watchdog (no 5 % "
        "EDE progress for 15 s: hold), which is off so that every method gets the whole step "
        "budget (the paper's singularity phases last over 400 steps).",
    }
    previous = cfg.out / "results.json"
    if cfg.report_only and previous.exists():  # keep what the runs were made with
        old = json.loads(previous.read_text()).get("meta", {})
        meta.update(
            {k: old[k] for k in ("command", "date", "machine", "executor", "workers") if k in old}
        )
    orders = {
        "j0": [f"J0 x{s:g}" for s in bs.J0_SCALES],
        "beta": [f"beta {b:g}" for b in bs.BETAS],
        "radius": [f"{m} R{r:g}" for m in bs.RADIUS_METHODS for r in bs.RADII_PX],
    }
    return write_report(rows, cfg.out, meta, orders), rows


def main(argv: list[str]) -> int:
    """Parse ``argv`` and run the battery."""
    cfg = parse(BatteryConfig, argv, "ddpmi bench battery", __doc__)
    try:
        bs.check_methods(cfg.methods)
    except ValueError as exc:
        print(f"ddpmi bench battery: {exc}", file=sys.stderr)
        return 2
    if cfg.seeds < 1 or cfg.workers < 1 or cfg.max_steps < 1:
        print(
            "ddpmi bench battery: --seeds, --workers and --max-steps must be >= 1", file=sys.stderr
        )
        return 2
    report, rows = run(cfg, argv)
    return finish_report(report, rows, cfg.json)
