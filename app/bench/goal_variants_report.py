"""The report of ``ddpmi bench beyond``: tables of convergence steps and tracking errors, and
the figures (matplotlib, Agg). Input: the rows of :func:`app.bench.goal_variants.run_one`."""

from __future__ import annotations

import collections
import math
import pathlib
from typing import Any

import numpy as np

Row = dict[str, Any]

DEFINITIONS = """\
EDE and ε per goal (the unit of every number below): target ‖tip − target‖ px; S-shape
‖κ − κd‖ of the two segment curvatures in 1/kpx (1/(1000 px); ε 0.5); mixed
√(Δu² + Δv² + (w Δκ)²) px with w = 2 px per 1/kpx (ε 1 px); sensor goals ‖p − pd‖ mm in
the sensor's unknown frame (ε 0.25 mm); paths: tracking error ‖tip(t) − Γd(t)‖ of the true
tip, px, RMS and max over the followed path (after converging on its start). Steps: control
periods (15 Hz) from Start to convergence, medians and 90th percentiles over the converged
runs. Methods: `paper` (Ĵ(0) = ones, β = 0.7, the paper's loop) and `ddpmi` (probing
initialisation, stall re-probe, informativeness gate). The console's unreachable-goal
watchdog is off unless `--watchdog` (as in `ddpmi bench battery`)."""


def _median(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.median(xs)) if xs else None


def _p90(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.percentile(xs, 90)) if xs else None


def _fmt(x: float | None, digits: int = 2) -> str:
    if x is None:
        return "–"
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.{digits}f}"


def _groups(rows: list[Row], exp: str, keys: tuple[str, ...]) -> dict[tuple, list[Row]]:
    out: dict[tuple, list[Row]] = collections.OrderedDict()
    for r in rows:
        if r["experiment"] == exp:
            out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return out


def convergence_table(rows: list[Row], exp: str, extra: tuple[str, ...] = ()) -> list[str]:
    """Markdown rows: robot, method, variant, converged k/n, steps median/p90, final EDE."""
    head = [
        "robot",
        "method",
        "variant",
        "converged",
        "steps (median)",
        "steps (p90)",
        "final EDE (median)",
        "unit",
        *extra,
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (robot, method, variant), rs in _groups(rows, exp, ("robot", "method", "variant")).items():
        ok = [r for r in rs if r.get("converged")]
        errors = sum(1 for r in rs if r.get("error"))
        unit = next((r["unit"] for r in rs if r.get("unit")), "")
        cells = [
            robot,
            method,
            variant,
            f"{len(ok)}/{len(rs)}" + (f" ({errors} errors)" if errors else ""),
            _fmt(_median([r["steps"] for r in ok])),
            _fmt(_p90([r["steps"] for r in ok])),
            _fmt(_median([r.get("final_ede") for r in rs])),
            unit,
        ]
        cells += [_fmt(_median([r.get(k) for r in rs])) for k in extra]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return lines


def paths_table(rows: list[Row]) -> list[str]:
    """Markdown rows of the path experiment: followed k/n, tracking RMS and max, approach."""
    head = [
        "robot",
        "method",
        "follower",
        "followed",
        "RMS px (median)",
        "max px (median)",
        "RMS px (best..worst)",
        "approach steps (median)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (robot, method, variant), rs in _groups(
        rows, "paths", ("robot", "method", "variant")
    ).items():
        done = [r for r in rs if r.get("phase") == "done" and (r.get("tracking") or {}).get("n")]
        rms = [r["tracking"]["rms"] for r in done]
        mx = [r["tracking"]["max"] for r in done]
        spread = f"{min(rms):.2f}..{max(rms):.2f}" if rms else "–"
        cells = [
            robot,
            method,
            variant,
            f"{len(done)}/{len(rs)}",
            _fmt(_median(rms)),
            _fmt(_median(mx)),
            spread,
            _fmt(_median([r.get("approach_steps") for r in done])),
        ]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return lines


def weights_table(rows: list[Row]) -> list[str]:
    """The inconsistent tip-and-bend goal: what each curvature weight gave up."""
    lines = [
        "| weight w (px per 1/kpx) | final tip error px | final curvature error 1/kpx |",
        "|---|---|---|",
    ]
    for r in rows:
        if r["experiment"] == "weights" and not r.get("error"):
            lines.append(
                f"| {r['curvature_weight']:g} | {_fmt(r.get('tip_error_px'))} |"
                f" {_fmt(r.get('kappa_error_kpx'), 3)} |"
            )
    return lines


def true_s_lines(rows: list[Row]) -> list[str]:
    """What the cm3 made of an S goal."""
    out = []
    for r in rows:
        if r["experiment"] == "true_s" and not r.get("error"):
            g = ", ".join(f"{x:.2f}" for x in r.get("final_gamma", []))
            d = ", ".join(f"{x:.2f}" for x in r.get("goal", []))
            out.append(
                f"- {r['method']} seed {r['seed']}: best EDE {_fmt(r.get('best_ede'))} /kpx,"
                f" final κ = ({g}) /kpx for the goal ({d}) /kpx;"
                f" {'converged' if r.get('converged') else 'not converged'}"
            )
    return out


def write_report(out: pathlib.Path, rows: list[Row], cfg: dict[str, Any]) -> pathlib.Path:
    """Write ``out/report.md`` and its figures; returns the report's path."""
    from app.bench.goal_variants_figures import write_figures

    figures = write_figures(out, rows)
    md = [
        "## Beyond the paper: S-shape and mixed goals, 3-D sensor feedback, moving targets",
        "",
        f"`ddpmi bench beyond` with {cfg}.",
        "",
        DEFINITIONS,
        "",
    ]
    sections = [
        ("s_shape", "### S-shape goals (cm3, two signed segment curvatures)", ()),
        (
            "mixed",
            "### Mixed goals: tip and bend in one weighted Γ",
            ("tip_error_px", "kappa_error_kpx"),
        ),
        ("sensors", "### Feedback from the camera, an EM tracker and an FBG fibre", ()),
        ("noise", "### EM tracker jitter (ddpmi)", ()),
    ]
    for exp, title, extra in sections:
        if any(r["experiment"] == exp for r in rows):
            md += [title, "", *convergence_table(rows, exp, extra), ""]
        if exp == "s_shape" and (lines := true_s_lines(rows)):
            md += [
                "A true S (opposite curvatures) on the cm3, whose single tendon pair bends the"
                " whole section one way:",
                "",
                *lines,
                "",
            ]
        if exp == "mixed" and any(r["experiment"] == "weights" for r in rows):
            md += [
                "An inconsistent goal (the tip of one reachable pose, the radius of another),"
                " cm3, ddpmi: the weight decides what gives way.",
                "",
                *weights_table(rows),
                "",
            ]
    if any(r["experiment"] == "paths" for r in rows):
        md += ["### Moving target: one 10 px circle in 15 s", "", *paths_table(rows), ""]
    md += ["### Figures", ""] + [f"![{name}]({name})" for name in figures] + [""]
    errors = [r for r in rows if r.get("error")]
    if errors:
        md += ["### Runs that could not start", ""]
        md += [
            f"- {r['experiment']} {r.get('robot')} {r.get('method')} seed {r.get('seed')}:"
            f" {r['error']}"
            for r in errors
        ]
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
