"""The project's performance targets for ``ddpmi``, checked against the battery (reported, never asserted)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from app.bench.report.stats import MethodStats
from app.control.phase_scoring import pool

#: (description, threshold) of every target.
TARGETS = {
    "success": "100 % success in every experiment",
    "oracle": "median steps <= 1.5 x oracle",
    "paper": "median steps <= 0.5 x paper",
    "recall": "contact recall >= 90 %",
    "delay": "median detection delay <= 3 steps",
    "fa": "<= 0.5 false alarms per 1000 contact-free steps",
}


def _mark(ok: bool) -> str:
    return "met" if ok else "**not met**"


def targets_section(stats: Sequence[MethodStats], method: str = "ddpmi") -> list[str]:
    """Markdown lines: each target, the measured value, met or not, and where it falls short."""
    mine = [s for s in stats if s.label == method]
    if not mine:
        return []
    by = {(s.experiment, s.label): s for s in stats}
    short_success = [f"{s.experiment} {100 * s.success:.0f} %" for s in mine if s.success < 1]
    ratios_o, ratios_p = [], []
    short_o, short_p = [], []
    for s in mine:
        o, p = by.get((s.experiment, "oracle")), by.get((s.experiment, "paper"))
        if o and o.median_steps > 0:
            ratios_o.append(s.median_steps / o.median_steps)
            if ratios_o[-1] > 1.5:
                short_o.append(f"{s.experiment} {ratios_o[-1]:.2f}")
        if p and p.median_steps > 0:
            ratios_p.append(s.median_steps / p.median_steps)
            if ratios_p[-1] > 0.5:
                short_p.append(f"{s.experiment} {ratios_p[-1]:.2f}")
    det = pool(s.detection for s in mine)
    armed = pool(s.detection_armed for s in mine)
    delay = float(np.median(det.delays)) if det.delays else math.nan
    rows = [
        ("success", f"{sum(s.success == 1 for s in mine)}/{len(mine)} experiments at 100 %",
         not short_success, short_success),
        ("oracle", f"median ratio {np.median(ratios_o):.2f}" if ratios_o else "no oracle runs",
         bool(ratios_o) and not short_o, short_o),
        ("paper", f"median ratio {np.median(ratios_p):.2f}" if ratios_p else "no paper runs",
         bool(ratios_p) and not short_p, short_p),
        ("recall", f"{100 * det.recall:.0f} % of {det.true_contacts} contacts "
         f"({100 * armed.recall:.0f} % of the {armed.true_contacts} made after arming)",
         det.true_contacts > 0 and det.recall >= 0.9, []),
        ("delay", f"{delay:g} steps", math.isfinite(delay) and delay <= 3, []),
        ("fa", f"{det.false_alarms_per_1000:.2f} (precision {100 * det.precision:.0f} %)",
         det.false_alarms_per_1000 <= 0.5, []),
    ]  # fmt: skip
    out = [f"## Targets for `{method}` (reported, not asserted)", "",
           "| target | measured | | short in |", "|---|---|---|---|"]  # fmt: skip
    for key, measured, ok, short in rows:
        where = "; ".join(short[:8]) + (" …" if len(short) > 8 else "")
        out.append(f"| {TARGETS[key]} | {measured} | {_mark(ok)} | {where} |")
    return out
