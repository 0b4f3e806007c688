"""Statistics of battery rows: success, steps to ε, final EDE, contact detection, vs oracle.

Conventions (stated in the report):

* success = converged (EDE <= ε) within ``max_steps``; a failed or crashed run counts
  ``max_steps`` steps, so medians and p90 stay defined and are honest about failures;
* contact detection is scored against the simulator's truth with
  :func:`app.control.phase_scoring.score_detection`, after merging true and detected
  intervals closer than :data:`MERGE_GAP` steps (a chattering contact is one contact), and
  pooled over all runs of a cell;
* steps relative to the oracle = this cell's median steps / the oracle's median steps on
  the same experiment, both over the seeds the oracle ran (it may run on fewer seeds).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from app.control.phase_scoring import DetectionScore, merge_close, pool, score_detection

MERGE_GAP = 5
"""Contact intervals closer than this many steps are merged before scoring."""


class MethodStats(NamedTuple):
    """One cell of the report: an experiment and a method (or variant)."""

    experiment: str
    """Row label, e.g. ``endowrist5/rigid_flat``."""
    label: str
    """Method or variant."""
    runs: int
    """Runs in the cell."""
    errors: int
    """Runs that crashed or could not start (counted as failures)."""
    success: float
    """Fraction of runs with EDE <= ε within max_steps."""
    median_steps: float
    """Median steps to ε (failures count max_steps)."""
    p90_steps: float
    """90th percentile of steps to ε (failures count max_steps)."""
    median_final_ede: float
    """Median final EDE, px (NaN when no run reported one)."""
    detection: DetectionScore
    """Contact detection pooled over the cell's runs."""
    detection_armed: DetectionScore
    """The same, counting only true contacts that began after the detector armed (left
    its learning phase): contacts made while Ĵ is still being learned cannot be told apart."""
    rel_oracle: float
    """median_steps / the oracle's median_steps on this experiment (NaN without oracle)."""

    @property
    def median_delay(self) -> float:
        """Median detection delay, steps (NaN when nothing was detected)."""
        d = self.detection.delays
        return float(np.median(d)) if d else math.nan


def steps_of(row: dict[str, Any]) -> int:
    """Steps to ε, or max_steps for a failed run."""
    if row.get("converged") and row.get("error") is None:
        return int(row["steps"])
    return int(row.get("max_steps", 1500))


def armed_at(row: dict[str, Any]) -> int | None:
    """First step labelled anything but ``learning`` (the detector armed), or None."""
    for p in row.get("phases") or []:
        if p.get("phase") != "learning":
            return int(p["start"])
    return None


def detection_of(row: dict[str, Any], *, armed_only: bool = False) -> DetectionScore:
    """Contact detection of one run against the simulator's truth (``armed_only``: true
    contacts that began before the detector armed are left out)."""
    truth = merge_close([tuple(x) for x in row.get("contacts_true") or []], MERGE_GAP)
    if armed_only:
        start = armed_at(row)
        truth = [] if start is None else [t for t in truth if t[0] >= start]
    det = merge_close([tuple(x) for x in row.get("contacts_detected") or []], MERGE_GAP)
    return score_detection(truth, det, int(row.get("steps") or 0))


def _cell(experiment: str, label: str, rows: Sequence[dict]) -> MethodStats:
    steps = np.array([steps_of(r) for r in rows], dtype=float)
    ede = [r["final_ede_px"] for r in rows if r.get("final_ede_px") is not None]
    ok = [r for r in rows if r.get("error") is None]
    return MethodStats(
        experiment=experiment,
        label=label,
        runs=len(rows),
        errors=len(rows) - len(ok),
        success=float(np.mean([bool(r.get("converged")) and r.get("error") is None for r in rows])),
        median_steps=float(np.median(steps)),
        p90_steps=float(np.percentile(steps, 90)),
        median_final_ede=float(np.median(ede)) if ede else math.nan,
        detection=pool(detection_of(r) for r in ok),
        detection_armed=pool(detection_of(r, armed_only=True) for r in ok),
        rel_oracle=math.nan,
    )


def summarize(rows: Iterable[dict], group: str = "main") -> list[MethodStats]:
    """Cells of one group, sorted by experiment then label, with steps relative to oracle."""
    cells: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        if r.get("group") == group:
            cells[(r["experiment"], r["label"])].append(r)
    stats = [_cell(e, m, rs) for (e, m), rs in cells.items()]
    out = []
    for s in stats:
        oracle = cells.get((s.experiment, "oracle"), [])
        seeds = {r["seed"] for r in oracle}
        mine = [steps_of(r) for r in cells[(s.experiment, s.label)] if r["seed"] in seeds]
        ref = float(np.median([steps_of(r) for r in oracle])) if oracle else 0.0
        rel = float(np.median(mine)) / ref if mine and ref > 0 else math.nan
        out.append(s._replace(rel_oracle=rel))
    return sorted(out, key=lambda s: (s.experiment, s.label))


def best_j0_scale(rows: Iterable[dict], default: float = 100.0) -> float:
    """The Ĵ(0) scale of the J0 study with the highest success, then the fewest median steps."""
    stats = summarize(rows, "j0")
    if not stats:
        return default
    best = min(stats, key=lambda s: (-s.success, s.median_steps))
    return float(best.label.split("x", 1)[1])
