"""The project's performance targets for ``ddpmi``, checked against the battery (reported, never asserted)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.bench.report.stats import MethodStats
from app.control.phase_scoring import pool

#: (description, threshold) of every target (issue 16).
TARGETS = {
    "success": "success >= 98 % in every experiment",
    "steps": "median steps <= max(0.6 x paper, 1.2 x oracle) in every experiment",
    "oracle": "median steps <= 1.5 x oracle in every experiment",
    "recall": "contact recall >= 90 %",
    "delay": "median detection delay <= 5 steps",
    "fa": "<= 1 false alarm per 1000 contact-free steps",
    "free": "free-space runs without a CONTACT label after learning >= 95 %",
}
_PHASE_TRIED = (
    "docs/design/control.md, *Phase detector*: window and κ, an online κ, faster forgetting,"
    " an arm-consistency gate, a bilinear body model, κ growing with the distance from where"
    " the model was learned, a relative blocked hypothesis, other thresholds, the controller's"
    " own shortfall as a confirmation, a cable pair's handover as slack, the body's shape;"
    " the drive's effort measured in the simulator and not built"
)
#: where the docs say what was tried for a target, and what (the report names it when unmet)
TRIED = {
    "success": "docs/method.md, *Tried and not kept* (what the failures are, over 60 seeds)",
    "steps": (
        "docs/method.md, *Tried and not kept*: persistent excitation, a larger tendon step,"
        " other play take-ups, no stall re-probe, the joint-limit margin on both robots, fewer"
        " settle calls, a tie-breaking step damping, null-space centring, a critically damped"
        " roll, a probe that pushes until the tip moves, a direction-keeping step"
    ),
    "oracle": "docs/method.md, *Tried and not kept*",
    "recall": _PHASE_TRIED,
    "delay": "docs/design/control.md, *Phase detector*",
    "fa": _PHASE_TRIED,
    "free": _PHASE_TRIED,
}
SUCCESS_MIN = 0.98
ORACLE_MAX = 1.5


def _mark(ok: bool) -> str:
    return "met" if ok else "**not met**"


def clean_after_learning(row: dict[str, Any]) -> bool:
    """No ``contact`` phase after the run's first learning phase ended."""
    phases = row.get("phases") or []
    learned = next((p["end"] for p in phases if p.get("phase") == "learning"), -1)
    return not any(p.get("phase") == "contact" and p["start"] > learned for p in phases)


def targets_section(
    stats: Sequence[MethodStats], method: str = "ddpmi", rows: Sequence[dict] = ()
) -> list[str]:
    """Markdown lines: each target, the measured value, met or not, and where it falls short."""
    mine = [s for s in stats if s.label == method]
    if not mine:
        return []
    by = {(s.experiment, s.label): s for s in stats}
    short_success = [
        f"{s.experiment} {100 * s.success:.0f} %" for s in mine if s.success < SUCCESS_MIN
    ]
    ratios_o, short_o, short_s, met_s = [], [], [], 0
    for s in mine:
        o, p = by.get((s.experiment, "oracle")), by.get((s.experiment, "paper"))
        if o and o.median_steps > 0:
            ratios_o.append(s.median_steps / o.median_steps)
            if ratios_o[-1] > ORACLE_MAX:
                short_o.append(f"{s.experiment} {ratios_o[-1]:.2f}")
        if o and p and o.median_steps > 0:
            bound = max(0.6 * p.median_steps, 1.2 * o.median_steps)
            if s.median_steps <= bound:
                met_s += 1
            else:
                short_s.append(f"{s.experiment} {s.median_steps:.0f} > {bound:.0f}")
    free = [
        r
        for r in rows
        if r.get("group") == "main" and r.get("label") == method and r.get("scene") == "free"
    ]
    clean = sum(clean_after_learning(r) for r in free)
    det = pool(s.detection for s in mine)
    armed = pool(s.detection_armed for s in mine)
    delay = float(np.median(det.delays)) if det.delays else math.nan
    table = [
        (
            "success",
            f"{sum(s.success >= SUCCESS_MIN for s in mine)}/{len(mine)} experiments "
            f"at >= {100 * SUCCESS_MIN:.0f} %",
            not short_success,
            short_success,
        ),
        (
            "steps",
            f"{met_s}/{met_s + len(short_s)} experiments",
            bool(met_s) and not short_s,
            short_s,
        ),
        (
            "oracle",
            f"median ratio {np.median(ratios_o):.2f}, worst {max(ratios_o):.2f}"
            if ratios_o
            else "no oracle runs",
            bool(ratios_o) and not short_o,
            short_o,
        ),
        (
            "recall",
            f"{100 * det.recall:.0f} % of {det.true_contacts} contacts "
            f"({100 * armed.recall:.0f} % of the {armed.true_contacts} made after arming)",
            det.true_contacts > 0 and det.recall >= 0.9,
            [],
        ),
        ("delay", f"{delay:g} steps", math.isfinite(delay) and delay <= 5, []),
        (
            "fa",
            f"{det.false_alarms_per_1000:.2f} (precision {100 * det.precision:.0f} %)",
            det.false_alarms_per_1000 <= 1.0,
            [],
        ),
        (
            "free",
            f"{clean}/{len(free)} runs" if free else "no free-space runs",
            bool(free) and clean >= 0.95 * len(free),
            [],
        ),
    ]
    out = [
        f"## Targets for `{method}` (reported, not asserted)",
        "",
        "| target | measured | | short in |",
        "|---|---|---|---|",
    ]
    for key, measured, ok, short in table:
        where = "; ".join(short[:17]) + (" …" if len(short) > 17 else "")
        out.append(f"| {TARGETS[key]} | {measured} | {_mark(ok)} | {where} |")
    unmet = [key for key, _, ok, _ in table if not ok]
    if unmet:
        out += ["", "What was tried for the targets not met:", ""]
        grouped: dict[str, list[str]] = {}  # the phase monitor's three targets share one
        for key in unmet:
            grouped.setdefault(TRIED[key], []).append(TARGETS[key])
        out += [f"- {'; '.join(names)}: {tried}." for tried, names in grouped.items()]
    return out
