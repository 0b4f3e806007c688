"""``report.md`` and ``results.json`` from the battery's rows (figures via :mod:`.figures`)."""

from __future__ import annotations

import json
import math
import pathlib
from collections import Counter, defaultdict
from collections.abc import Sequence
from typing import Any

from app.bench.report import figures
from app.bench.report.reproduction import goals_section, reproduction_section
from app.bench.report.stats import MERGE_GAP, MethodStats, summarize
from app.bench.report.targets import targets_section

METHOD_ORDER = ("ddpmi", "paper", "yip2014", "pmd", "oracle")


def _f(x: float, digits: int = 0) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _pct(x: float) -> str:
    return _f(100 * x) + " %"


def _order(label: str) -> tuple[int, str]:
    return (METHOD_ORDER.index(label) if label in METHOD_ORDER else len(METHOD_ORDER), label)


def cell_table(stats: Sequence[MethodStats], *, detection: bool = True) -> list[str]:
    """A markdown table, one row per method/variant."""
    head = "| method | runs | success | median steps | p90 steps | final EDE px | × oracle |"
    sep = "|---|---|---|---|---|---|---|"
    if detection:
        head += " contacts | precision | recall | recall (armed) | delay (median) | FA / 1000 |"
        sep += "---|---|---|---|---|---|"
    out = [head, sep]
    for s in sorted(stats, key=lambda s: _order(s.label)):
        err = f" ({s.errors} err)" if s.errors else ""
        line = (
            f"| {s.label} | {s.runs}{err} | {_pct(s.success)} | {_f(s.median_steps)} | "
            f"{_f(s.p90_steps)} | {_f(s.median_final_ede, 2)} | {_f(s.rel_oracle, 2)} |"
        )
        if detection:
            d = s.detection
            a = s.detection_armed
            armed = f"{_pct(a.recall)} of {a.true_contacts}" if a.true_contacts else "–"
            line += (
                f" {d.true_contacts} | {_pct(d.precision)} | "
                f"{_pct(d.recall) if d.true_contacts else '–'} | {armed} | "
                f"{_f(s.median_delay)} | {_f(d.false_alarms_per_1000, 2)} |"
            )
        out.append(line)
    return out


def main_table(stats: Sequence[MethodStats]) -> list[str]:
    """Experiments x methods: success rate and median steps (the report's main table)."""
    labels = sorted({s.label for s in stats}, key=_order)
    by = {(s.experiment, s.label): s for s in stats}
    out = ["| experiment | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    for exp in sorted({s.experiment for s in stats}):
        cells = []
        for lab in labels:
            s = by.get((exp, lab))
            cells.append("–" if s is None else f"{_pct(s.success)} / {_f(s.median_steps)}")
        out.append(f"| {exp} | " + " | ".join(cells) + " |")
    return out


def _strip(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in ("frame", "trace")}


def _figures_for(group: str, rows: Sequence[dict], out: pathlib.Path) -> dict[str, str]:
    """experiment -> figure file name, one figure per experiment (its traced seed)."""
    traced: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        if r.get("group") == group and r.get("trace"):
            traced[r["experiment"]].append(r)
    names = {}
    for exp, rs in sorted(traced.items()):
        name = f"{group}_{exp.replace('/', '_').replace(' ', '_')}.png"
        figures.experiment_figure(exp, rs, out / name)
        names[exp] = name
    return names


def _study(title: str, group: str, rows, out: pathlib.Path, order: Sequence[str]) -> list[str]:
    stats = summarize(rows, group)
    if not stats:
        return []
    by = {s.label: s for s in stats}
    labels = [lab for lab in order if lab in by] + sorted(set(by) - set(order))
    lines = [f"## {title}", "", *cell_table([by[lab] for lab in labels], detection=False), ""]
    fig = figures.study_figure(
        title, [r for r in rows if r.get("group") == group], out / f"{group}_study.png", labels
    )
    bar = figures.steps_bar_figure(
        title,
        labels,
        [by[lab].median_steps for lab in labels],
        [by[lab].p90_steps for lab in labels],
        out / f"{group}_steps.png",
    )
    lines += [f"![{title}]({fig.name})", "", f"![{title}: steps]({bar.name})", ""]
    return lines


def _notes(rows: Sequence[dict]) -> list[str]:
    """One line per distinct ``note`` carried by rows (e.g. runs merged from another run)."""
    notes = Counter((r.get("group"), r["note"]) for r in rows if r.get("note"))
    return [f"Note: {n} {group} runs: {note}." for (group, note), n in sorted(notes.items())] + (
        [""] if notes else []
    )


def _partial(rows: Sequence[dict], meta: dict[str, Any]) -> list[str]:
    """A warning line when fewer runs were logged than planned (an interrupted battery)."""
    planned = int(meta.get("planned_runs") or 0)
    if not planned or len(rows) >= planned:
        return []
    seeds = sorted({r["seed"] for r in rows if r.get("group") == "main"})
    return [
        f"**Partial battery: {len(rows)} of {planned} planned runs** (interrupted; "
        "`--resume` runs the rest). Runs go in seed order, so every table has fewer "
        f"seeds than asked: main-table seeds logged {seeds[:1] + seeds[-1:] if seeds else []}"
        " (the last one partly).",
        "",
    ]


def _errors(rows: Sequence[dict]) -> list[str]:
    errs = Counter(
        (r["experiment"], r["label"], (r.get("error") or "")[:160]) for r in rows if r.get("error")
    )
    if not errs:
        return ["No run crashed or failed to start.", ""]
    out = ["| experiment | method | error | runs |", "|---|---|---|---|"]
    for (exp, lab, msg), n in sorted(errs.items()):
        out.append(f"| {exp} | {lab} | {msg.replace('|', '/')} | {n} |")
    return out + [""]


def write_report(
    rows: Sequence[dict],
    out: pathlib.Path,
    meta: dict[str, Any],
    study_orders: dict[str, Sequence[str]],
) -> pathlib.Path:
    """Write ``results.json``, the figures and ``report.md`` into ``out``; returns report.md."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(
        json.dumps(
            {"meta": meta, "runs": [_strip(r) for r in rows]}, separators=(",", ":"), default=str
        )
    )
    main = summarize(rows, "main")
    figs = _figures_for("main", rows, out)
    lines = [
        "# DD-PMI benchmark battery",
        "",
        f"`{meta.get('command', 'ddpmi bench battery')}` on {meta.get('machine', '?')}, "
        f"{meta.get('date', '')}: {len(rows)} runs in {meta.get('wall_s', 0) / 60:.1f} min "
        f"({meta.get('executor', 'local')}, {meta.get('workers', 2)} workers).",
        "",
        *_partial(rows, meta),
        "Conventions: success = EDE <= ε (1 px) within the step budget "
        f"({meta.get('max_steps', 1500)} steps); failed or crashed runs count the full budget "
        "in medians and p90; final EDE is the last step's filtered EDE; contact detection is "
        "the online phase detector (`app/control/phases.py`) scored against the simulator's "
        f"contact truth (intervals closer than {MERGE_GAP} steps merged, pooled over runs); "
        "recall (armed) counts only contacts that began after the detector left its learning "
        "phase; FA / 1000 = false alarms per 1000 contact-free steps; × oracle = median steps / "
        "the oracle's median steps on the same experiment, over the seeds the oracle ran. "
        f"{meta.get('render_note', '')}",
        "",
        *_notes(rows),
        "## Main table (success rate / median steps to ε)",
        "",
        *main_table(main),
        "",
        *targets_section(main, rows=rows),
        "",
        *reproduction_section(rows, main),
        *goals_section(rows, main, out),
    ]
    by_exp: dict[str, list[MethodStats]] = defaultdict(list)
    for s in main:
        by_exp[s.experiment].append(s)
    lines += ["## Per experiment", ""]
    for exp, stats in sorted(by_exp.items()):
        lines += [f"### {exp}", "", *cell_table(stats), ""]
        if exp in figs:
            lines += [f"![{exp}]({figs[exp]})", ""]
    cand = summarize(rows, "candidates")
    if cand:
        lines += ["## Candidates for the `ddpmi` default", "", *candidates_table(cand), ""]
    lines += _study("Ĵ(0) scale (β = 0.7)", "j0", rows, out, study_orders.get("j0", ()))
    lines += _study("β with the best Ĵ(0)", "beta", rows, out, study_orders.get("beta", ()))
    lines += _study(
        "Radius of curvature (cm3, free)", "radius", rows, out, study_orders.get("radius", ())
    )
    rendered = summarize(rows, "rendered")
    if rendered:
        lines += ["## Rendered subset (camera + marker tracker in the loop)", ""]
        for exp in sorted({s.experiment for s in rendered}):
            cells = [s for s in rendered if s.experiment == exp]
            lines += [f"### {exp}, rendered", "", *cell_table(cells), ""]
    lines += ["## Crashed or failed runs", "", *_errors(rows)]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def candidates_table(stats: Sequence[MethodStats]) -> list[str]:
    """Per candidate: pooled success, median of the per-experiment medians, worst cell."""
    per: dict[str, list[MethodStats]] = defaultdict(list)
    for s in stats:
        per[s.label].append(s)
    out = [
        "| candidate | experiments | runs | success (all) | worst experiment | "
        "median of medians | worst p90 |",
        "|---|---|---|---|---|---|---|",
    ]
    for lab, ss in sorted(per.items()):
        runs = sum(s.runs for s in ss)
        succ = sum(s.success * s.runs for s in ss) / max(1, runs)
        worst = min(ss, key=lambda s: s.success)
        med = sorted(s.median_steps for s in ss)[len(ss) // 2]
        out.append(
            f"| {lab} | {len(ss)} | {runs} | {_pct(succ)} | {worst.experiment} "
            f"({_pct(worst.success)}) | {_f(med)} | {_f(max(s.p90_steps for s in ss))} |"
        )
    return out
