"""The paper's reported figures beside the battery's ``paper`` configuration, and the goals.

* :func:`reproduction_section`: each figure the paper reports (Alambeigi et al., Results)
  beside what our ``paper`` preset measured on the matching experiment, the ratio, and what
  in the simulator explains the difference (numbers measured in the same battery).
* :func:`goals_section`: how far the sampled targets lie from the start and how many runs
  touch an obstacle, beside the same figures of an earlier battery (``before_plant.json``
  in the report folder: the numbers before the cm3's cable-pair coupling).
"""

from __future__ import annotations

import json
import math
import pathlib
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.bench.report.stats import MethodStats, steps_of

#: File of the earlier battery's goal figures, looked for in the report folder.
BEFORE_FILE = "before_plant.json"
OBSTRUCTED_5MM = (
    "rigid_flat",
    "rigid_convex",
    "deformable_flat",
    "deformable_convex",
    "air_cushion",
    "heart_phantom",
)


def _median(xs: Sequence[float]) -> float:
    return float(np.median(xs)) if len(xs) else math.nan


def _f(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.0f}"


def start_distance(row: dict[str, Any]) -> float:
    """Start-to-target distance of a tip-target run, px (NaN when not recorded)."""
    s, t = row.get("start_px"), row.get("target_px")
    if s is None or t is None:
        return math.nan
    return float(np.hypot(t[0] - s[0], t[1] - s[1]))


def learning_end(row: dict[str, Any]) -> float:
    """Last step of the run's first learning phase (the paper's "learning" length)."""
    for p in row.get("phases") or ():
        if p.get("phase") == "learning":
            return float(p["end"])
    return math.nan


def _cells(rows: Sequence[dict], group: str, label: str, experiments) -> list[dict]:
    return [
        r
        for r in rows
        if r.get("group") == group
        and r.get("label") == label
        and r.get("experiment") in experiments
    ]


def reproduction_section(rows: Sequence[dict], main: Sequence[MethodStats]) -> list[str]:
    """Markdown: the paper's figures, ours (``paper`` preset), the ratio, the explanation."""
    by = {(s.experiment, s.label): s for s in main}
    free5 = _cells(rows, "main", "paper", ("endowrist5/free",))
    dist5 = _median([d for r in free5 if math.isfinite(d := start_distance(r))])
    learn5 = _median([x for r in free5 if math.isfinite(x := learning_end(r))])
    j0 = {
        lab: _median(
            [steps_of(r) for r in rows if r.get("group") == "j0" and r.get("label") == lab]
        )
        for lab in ("J0 x1", "J0 x100")
    }
    shape = by.get(("cm3/free shape", "paper"))
    obst = [
        by[(f"endowrist5/{s}", "paper")]
        for s in OBSTRUCTED_5MM
        if (f"endowrist5/{s}", "paper") in by
    ]
    obst_rows = _cells(rows, "main", "paper", tuple(f"endowrist5/{s}" for s in OBSTRUCTED_5MM))
    dist_obst = _median([d for r in obst_rows if math.isfinite(d := start_distance(r))])
    cm3_flat = by.get(("cm3/rigid_flat", "paper"))
    lo = min((s.median_steps for s in obst), default=math.nan)
    hi = max((s.median_steps for s in obst), default=math.nan)

    def ratio(ours: float, paper: float) -> str:
        return "–" if not (math.isfinite(ours) and paper) else f"{ours / paper:.2f}"

    lines = [
        "## Reproduction: the paper's figures beside our `paper` configuration",
        "",
        "The paper's numbers are read off its text (Results); ours are medians of the `paper` "
        "preset (Ĵ(0) = ones, β = 0.7, Λ = 2 1/s, 15 Hz, ε = 1 px) in this battery.",
        "",
        "| paper's experiment | paper | ours | ratio | what in the simulator explains it |",
        "|---|---|---|---|---|",
        f"| learning phase, 5 mm free (Fig. c1) | ≈ 124 steps | {_f(learn5)} steps "
        f"(converged after {_f(by[('endowrist5/free', 'paper')].median_steps) if ('endowrist5/free', 'paper') in by else '–'}) "
        f"| {ratio(learn5, 124)} | targets are {_f(dist5)} px from the start (median), the "
        "paper's 5 mm free trial travels ≈ 200 px; our steps are bounded (0.01 rad of wrist, "
        "0.02 rad of roll), so Ĵ = ones is corrected within a few dozen saturated steps |",
        f"| Ĵ(0) = 100 x ones, 5 mm free (Fig. 16) | ≈ 160 iterations | {_f(j0['J0 x100'])} "
        f"| {ratio(j0['J0 x100'], 160)} | the same short moves; the scale only changes how "
        "long the step stays saturated, which the step bound caps |",
        f"| Ĵ(0) = ones, 5 mm free (Fig. 16) | ≈ 440 iterations | {_f(j0['J0 x1'])} "
        f"| {ratio(j0['J0 x1'], 440)} | the paper's ×3 between ones and ×100 needs long "
        "unbounded learning; with a step box both start at full speed (no ×3 here) |",
        f"| shape control, 3 mm CM (Fig. d1) | ≈ 50 steps | "
        f"{_f(shape.median_steps) if shape else '–'} "
        f"| {ratio(shape.median_steps if shape else math.nan, 50)} | one radius feature "
        "(N = 1, n = 3): a cable step of 0.05 mm changes the radius by a few px; the cm3's "
        "slack and 0.3 mm friction loop add dead steps at every reversal |",
        f"| obstructed, 5 mm (Figs. e1, e3–e6) | 150–600 steps | {_f(lo)}–{_f(hi)} "
        f"(medians of {len(obst)} scenes) | {ratio(lo, 150)}–{ratio(hi, 600)} | targets "
        f"{_f(dist_obst)} px away (median) against 200–400 px in the paper's figures; "
        "rigid-body contact without surface texture; no camera latency |",
        f"| 3 mm CM, rigid flat (Fig. e2) | > 157 steps | "
        f"{_f(cm3_flat.median_steps) if cm3_flat else '–'} "
        f"| {ratio(cm3_flat.median_steps if cm3_flat else math.nan, 157)} | short moves as "
        "above; slack shows as dead steps where the loose cable is pulled |",
        "",
    ]
    return lines


def _goal_figures(rows: Sequence[dict]) -> dict[str, dict[str, float]]:
    per: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        if r.get("group") == "main":
            per[r["experiment"]].append(r)
    out = {}
    for exp, rs in per.items():
        seeds: dict[int, float] = {}
        for r in rs:
            d = start_distance(r)
            if math.isfinite(d):
                seeds.setdefault(int(r["seed"]), d)
        out[exp] = {
            "median_start_to_target_px": _median(list(seeds.values())),
            "contact_share": float(np.mean([bool(r.get("contacts_true")) for r in rs])),
        }
    return out


def goals_section(
    rows: Sequence[dict], main: Sequence[MethodStats], folder: pathlib.Path
) -> list[str]:
    """Markdown: start-to-target distance, share of runs with contact and the oracle, before
    (``before_plant.json`` in ``folder``, when present) and now."""
    now = _goal_figures(rows)
    if not now:
        return []
    path = folder / BEFORE_FILE
    before = json.loads(path.read_text()) if path.is_file() else {"experiments": {}}
    old = before.get("experiments", {})
    by = {(s.experiment, s.label): s for s in main}
    lines = [
        "## Goals and the oracle, before and after the cm3's cable-pair coupling",
        "",
        f"Before: {before.get('source', 'no earlier battery in the report folder')}. "
        "Distance: median over seeds of |target − start tip| (tip targets); contact: share of "
        "all main runs (every method) in which the robot touched an obstacle.",
        "",
        "| experiment | start-to-target px (before / now) | runs with contact (before / now) "
        "| oracle success (before / now) | oracle median steps (before / now) |",
        "|---|---|---|---|---|",
    ]

    def pct(x) -> str:
        return "–" if x is None or not math.isfinite(x) else f"{100 * x:.0f} %"

    def num(x) -> str:
        return "–" if x is None or not math.isfinite(x) else f"{x:.0f}"

    for exp in sorted(now):
        b, n = old.get(exp, {}), now[exp]
        o = by.get((exp, "oracle"))
        lines.append(
            f"| {exp} | {num(b.get('median_start_to_target_px', math.nan))} / "
            f"{num(n['median_start_to_target_px'])} | {pct(b.get('contact_share', math.nan))} / "
            f"{pct(n['contact_share'])} | {pct(b.get('oracle_success', math.nan))} / "
            f"{pct(o.success if o else math.nan)} | {num(b.get('oracle_median_steps', math.nan))}"
            f" / {num(o.median_steps if o else math.nan)} |"
        )
    return [*lines, ""]
