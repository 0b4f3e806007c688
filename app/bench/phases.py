"""``ddpmi bench phases``: the phase monitor's contact detection, recorded once, replayed offline.

``record`` runs headless battery-style sessions (``--no-render``, the unreachable-goal
watchdog off, as in ``ddpmi bench battery``) and saves, per run, every input the engine
gave the phase detector (one ``.npz`` per run) plus the simulator's true contact flag.
``score`` replays :class:`app.control.phases.PhaseDetector` on those logs (no simulation:
seconds for a whole set) and prints recall, median delay, false alarms per 1000
contact-free steps and the share of free-space runs with no CONTACT label, per robot and
overall, scored exactly as the battery's report scores them
(:func:`app.bench.report.stats.detection_of`).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
from collections.abc import Iterable, Sequence
from typing import Any, Literal

import numpy as np
import tyro

from app.backend.cli import json_out
from app.backend.cli.args import parse
from app.control.phase_scoring import intervals_from_flags
from app.control.phases import CONTACT, LEARNING, PhaseConfig, PhaseDetector

#: detector inputs logged per step (keyword arguments of PhaseDetector.update)
FIELDS = (
    "dgamma",
    "prediction",
    "ymm",
    "converged",
    "probing",
    "theta",
    "points",
    "points_valid",
    "step_scale",
    "backlash",
)


@dataclasses.dataclass(frozen=True)
class PhasesConfig:
    """Options of ``ddpmi bench phases``."""

    action: tyro.conf.Positional[Literal["record", "score"]]
    """``record``: run sessions and log the detector's inputs; ``score``: replay the logs."""
    data: pathlib.Path = pathlib.Path("phase-data")
    """Directory of the per-run logs (one ``.npz`` each)."""
    seeds: tuple[int, ...] = (100, 101, 102, 103, 104, 105)
    """Seeds to record (keep them apart from the battery's 0..19)."""
    robots: tuple[str, ...] = ("endowrist5", "cm3")
    """Robots to record."""
    scenes: tuple[str, ...] | None = None
    """Scenes to record; None: the battery's eight (plus cm3 shape control in free space)."""
    methods: tuple[str, ...] = ("ddpmi",)
    """Controllers to record."""
    max_steps: int = 1500
    """Step budget of one run (as the battery's)."""
    json: bool = False
    """Print one JSON object on stdout (``record``: the folder and its run count; ``score``:
    the figures)."""


def _log_runs(specs: Sequence[Any], out: pathlib.Path) -> None:
    """Run each battery spec and save the detector inputs per step (patches the engine's
    detector class for the duration, as ``benchmark_engine_config`` wraps its config)."""
    from app.backend.engine import core as engine_mod
    from app.backend.session.headless import RunConfig, run_session
    from app.bench.battery_worker import _radius, benchmark_engine_config, sample_goal
    from app.bench.progress import note, track

    benchmark_engine_config()
    pending: list[dict[str, Any]] = []

    class LoggingDetector(PhaseDetector):
        def update(self, **kw: Any):
            pending.append({k: np.array(v, dtype=float) for k, v in kw.items() if v is not None})
            return super().update(**kw)

    original = engine_mod.PhaseDetector
    engine_mod.PhaseDetector = LoggingDetector  # type: ignore[misc]
    try:
        for spec in track(specs, "phases"):
            path = out / f"{spec.robot}__{spec.scene}__{spec.goal}__{spec.method}__{spec.seed}.npz"
            if path.exists():
                continue
            steps: list[dict[str, Any]] = []

            def on_step(rec, steps=steps) -> None:
                kw = pending.pop() if pending else None
                pending.clear()
                steps.append(
                    {"inputs": kw, "contact": bool(rec.contact_true), "phase": rec.phase.value}
                )

            if spec.goal == "radius":
                goal: dict[str, Any] = {"radius": _radius(spec)}
            else:  # sampled (and oracle-checked) before, not logged
                drawn = sample_goal(spec)
                if drawn["error"]:
                    note(f"{path.name}: goal: {drawn['error']}")
                    continue
                goal = {"target": "{!r},{!r}".format(*drawn["target_px"])}
            cfg = RunConfig(
                robot=spec.robot,
                scene=spec.scene,
                method=spec.method,
                seed=spec.seed,
                max_steps=spec.max_steps,
                render=False,
                **goal,
            )
            t0 = time.perf_counter()
            pending.clear()
            try:
                result, _ = run_session(cfg, on_step=on_step)
            except Exception as exc:  # noqa: BLE001 - a run that cannot start is skipped
                note(f"{path.name}: {type(exc).__name__}: {exc}")
                continue
            _save(path, steps, {**result, "goal": spec.goal})
            note(
                f"{path.name}: {len(steps)} steps, converged {result['converged']}, "
                f"{time.perf_counter() - t0:.1f} s"
            )
    finally:
        engine_mod.PhaseDetector = original  # type: ignore[misc]


def _save(path: pathlib.Path, steps: list[dict[str, Any]], result: dict[str, Any]) -> None:
    has = np.array([s["inputs"] is not None for s in steps], dtype=bool)
    first: dict[str, Any] = next((s["inputs"] for s in steps if s["inputs"] is not None), {})
    arrays: dict[str, np.ndarray] = {"has": has}
    for name in FIELDS:
        if name not in first:
            continue
        shape = np.shape(first[name])
        a = np.full((len(steps), *shape), np.nan)
        for i, s in enumerate(steps):
            if s["inputs"] is not None and name in s["inputs"]:
                a[i] = s["inputs"][name]
        arrays[name] = a
    arrays["contact"] = np.array([s["contact"] for s in steps], dtype=bool)
    arrays["engine_phase"] = np.array([s["phase"] for s in steps])
    meta = {
        k: result[k]
        for k in (
            "robot",
            "scene",
            "method",
            "seed",
            "goal",
            "converged",
            "steps",
            "contacts_true",
            "contacts_detected",
        )
    }
    np.savez_compressed(path, meta=np.asarray(json.dumps(meta)), **arrays)  # type: ignore[arg-type]


def load_runs(data: pathlib.Path) -> list[dict[str, Any]]:
    """Every logged run in ``data``: its arrays and ``meta``."""
    runs = []
    for p in sorted(data.glob("*.npz")):
        with np.load(p) as z:
            run = {k: z[k] for k in z.files if k != "meta"}
            run["meta"] = json.loads(str(z["meta"]))
        runs.append(run)
    return runs


def replay(run: dict[str, Any], config: PhaseConfig | None = None) -> list[str]:
    """The phase label of every step of ``run`` with a fresh detector."""
    det = PhaseDetector(config)
    label, out = LEARNING, []
    for i, has in enumerate(run["has"]):
        if has:
            kw = {k: run[k][i] for k in FIELDS if k in run}
            for flag in ("converged", "probing"):
                if flag in kw:
                    kw[flag] = bool(kw[flag])
            kw["ymm"] = float(kw["ymm"])
            if "points_valid" in kw:
                kw["points_valid"] = kw["points_valid"].astype(bool)
            label = det.update(**kw).phase
        out.append(label)
    return out


def row_of(run: dict[str, Any], labels: Sequence[str]) -> dict[str, Any]:
    """A battery-like row (the keys :mod:`app.bench.report.stats` reads) for replayed labels."""
    m = run["meta"]
    return {
        "steps": m["steps"],
        "contacts_true": [list(x) for x in intervals_from_flags(run["contact"])],
        "contacts_detected": [list(x) for x in intervals_from_flags(x == CONTACT for x in labels)],
        "phases": [
            {"phase": lab, "start": i}
            for i, lab in enumerate(labels)
            if i == 0 or labels[i - 1] != lab
        ],
    }


def summary(runs: Iterable[dict[str, Any]], config: PhaseConfig | None = None) -> dict[str, Any]:
    """Detection figures per robot and overall for ``config`` replayed on ``runs``."""
    from app.bench.report.stats import detection_of
    from app.control.phase_scoring import pool

    per: dict[str, list] = {}
    free: dict[str, list[bool]] = {}
    for run in runs:
        m = run["meta"]
        labels = replay(run, config)
        row = row_of(run, labels)
        for key in (m["robot"], "all"):
            per.setdefault(key, []).append(detection_of(row))
            if m["scene"] == "free":
                free.setdefault(key, []).append(CONTACT not in labels)
    out = {}
    for key, scores in per.items():
        d = pool(scores)
        out[key] = {
            "contacts": d.true_contacts,
            "recall": round(d.recall, 3),
            "median_delay": float(np.median(d.delays)) if d.delays else None,
            "fa_per_1000": round(d.false_alarms_per_1000, 2),
            "false_alarms": d.false_alarms,
            "free_runs_without_contact": round(float(np.mean(free[key])), 3)
            if free.get(key)
            else None,
        }
    return out


def _specs(cfg: PhasesConfig) -> list[Any]:
    from app.bench import battery_specs as bs

    scenes = cfg.scenes or bs.SCENES
    one = bs.main_specs(cfg.robots, scenes, cfg.methods, 1, max_steps=cfg.max_steps)
    return [dataclasses.replace(s, seed=seed, trace=False) for seed in cfg.seeds for s in one]


def main(argv: list[str]) -> int:
    """Parse ``argv`` and record or score."""
    cfg = parse(PhasesConfig, argv, "ddpmi bench phases", __doc__)
    if cfg.action == "record":
        cfg.data.mkdir(parents=True, exist_ok=True)
        _log_runs(_specs(cfg), cfg.data)
        if cfg.json:
            print(json_out.dumps({"data": str(cfg.data), "runs": len(load_runs(cfg.data))}))
        return 0
    runs = load_runs(cfg.data)
    if not runs:
        print(f"ddpmi bench phases: no runs in {cfg.data}", file=sys.stderr)
        return 2
    res = summary(runs)
    if cfg.json:
        print(json_out.dumps(res))
    else:
        for key, v in res.items():
            print(f"{key:>10}: " + ", ".join(f"{k} {x}" for k, x in v.items()))
    return 0
