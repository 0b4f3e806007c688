"""Figures in the paper's style: (a) image-plane trajectory over the first camera frame,
(b) EDE vs step with the phases shaded, (c) YMM vs step; and the parameter-study plots.

PNG files are written small (80 dpi, a 128-colour palette) so that a committed report stays
light. Matplotlib runs headless (Agg).
"""

from __future__ import annotations

import io
import math
import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np

PHASE_COLOURS = {
    "learning": "#fff2b3",
    "converging": "#d6e9ff",
    "contact": "#ffd0d0",
    "converged": "#d8f5d0",
}
METHOD_COLOURS = {
    "ddpmi": "#d62728",
    "paper": "#1f77b4",
    "yip2014": "#9467bd",
    "oracle": "#2ca02c",
    "pmd": "#8c564b",
}
DPI = 80


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_small(fig, path: pathlib.Path) -> pathlib.Path:
    """Save ``fig`` as a palette PNG (a few tens of kB) and close it."""
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    _plt().close(fig)
    buf.seek(0)
    img = Image.open(buf).convert("RGB").quantize(colors=128, method=Image.Quantize.FASTOCTREE)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path, optimize=True)
    return path


def shade_phases(ax, steps: Sequence[int], phases: Sequence[str]) -> None:
    """Shade consecutive runs of the same phase label behind a step plot."""
    if not steps:
        return
    start = 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            colour = PHASE_COLOURS.get(phases[start])
            if colour:
                ax.axvspan(steps[start], steps[i - 1] + 1, color=colour, lw=0, zorder=0)
            start = i


def _contact_bar(ax, steps: Sequence[int], contact: Sequence[bool]) -> None:
    """True contact as a dark strip along the bottom of an axis (axes fraction 0..0.04)."""
    xs = [s for s, c in zip(steps, contact, strict=False) if c]
    if xs:
        ax.scatter(
            xs,
            [0.02] * len(xs),
            transform=ax.get_xaxis_transform(),
            marker="|",
            s=30,
            color="k",
            lw=1,
            label="true contact",
        )


def _positive(values: Sequence[float]) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    return np.where(np.isfinite(a) & (a > 0), a, np.nan)


def _log_limits(ax, series: Sequence[np.ndarray]) -> None:
    """Clip a log axis to the bulk of the data (Ĵ(0) = ones has YMM 0, probing YMM ~1e-15)."""
    vals = np.concatenate([s[np.isfinite(s)] for s in series if np.isfinite(s).any()] or [[]])
    if vals.size:
        lo, hi = np.percentile(vals, 2), np.max(vals)
        ax.set_ylim(lo / 3, hi * 3)


def experiment_figure(
    title: str, rows: Sequence[dict[str, Any]], path: pathlib.Path
) -> pathlib.Path:
    """One experiment, one seed, every method: (a) trajectory, (b) EDE, (c) YMM.

    The primary method (``ddpmi`` if present) has its phases shaded in (b).
    """
    plt = _plt()
    rows = [r for r in rows if r.get("trace")]
    primary = next((r for r in rows if r["label"] == "ddpmi"), rows[0])
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(12, 3.4))
    frame = primary.get("frame")
    if frame is not None:
        a.imshow(np.asarray(frame), extent=(0, frame.shape[1], frame.shape[0], 0))
    for r in rows:
        pts = [p for p in r["trace"]["points"] if p]
        colour = METHOD_COLOURS.get(r["label"], None)
        lw = 2.0 if r is primary else 1.0
        if pts and r["goal"] == "target":
            tip = np.array([p[0] for p in pts])
            a.plot(tip[:, 0], tip[:, 1], color=colour, lw=lw, label=r["label"])
        elif pts and r is primary:  # shape control: the curvature points, first and last
            first, last = np.array(pts[0]), np.array(pts[-1])
            a.plot(first[:, 0], first[:, 1], "o-", color="lime", ms=4)
            a.plot(last[:, 0], last[:, 1], "o-", color="red", ms=4)
    tip0 = [p for p in primary["trace"]["points"] if p]
    if tip0 and primary["goal"] == "target":
        a.plot(*tip0[0][0], "o", color="lime", ms=6, mec="k", label="start")
        gd = primary["trace"]["gamma_d"]
        if len(gd) == 2:
            a.plot(gd[0], gd[1], "o", color="red", ms=6, mec="k", label="target")
    a.set(title="(a) image-plane trajectory", xlabel="u [px]", ylabel="v [px]")
    if frame is not None:
        a.set_xlim(0, frame.shape[1])
        a.set_ylim(frame.shape[0], 0)
    else:
        a.invert_yaxis()
    if a.get_legend_handles_labels()[0]:
        a.legend(fontsize=6, loc="best")
    tr = primary["trace"]
    shade_phases(b, tr["step"], tr["phase"])
    for r in rows:
        t = r["trace"]
        b.plot(
            t["step"],
            _positive(t["ede"]),
            color=METHOD_COLOURS.get(r["label"]),
            lw=2.0 if r is primary else 0.9,
            label=r["label"],
        )
        c.plot(
            t["step"],
            _positive(t["ymm"]),
            color=METHOD_COLOURS.get(r["label"]),
            lw=2.0 if r is primary else 0.9,
            label=r["label"],
        )
    _log_limits(c, [_positive(r["trace"]["ymm"]) for r in rows])
    _contact_bar(b, tr["step"], tr["contact"])
    b.axhline(primary.get("eps_px") or 1.0, color="k", ls=":", lw=0.8)
    b.set(
        title=f"(b) EDE, phases of {primary['label']}",
        xlabel="step",
        ylabel="EDE [px]",
        yscale="log",
    )
    b.legend(fontsize=6, loc="upper right")
    c.set(title="(c) YMM of Ĵ", xlabel="step", ylabel="YMM", yscale="log")
    fig.suptitle(f"{title} (seed {primary['seed']})", fontsize=10)
    return save_small(fig, path)


def study_figure(
    title: str, rows: Sequence[dict[str, Any]], path: pathlib.Path, order: Sequence[str]
) -> pathlib.Path:
    """A parameter study, one seed: EDE vs step and YMM vs step per variant (paper Figs. 16/17)."""
    plt = _plt()
    traced = {r["label"]: r for r in rows if r.get("trace")}
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.4))
    cmap = plt.get_cmap("viridis")
    labels = [lab for lab in order if lab in traced]
    for k, lab in enumerate(labels):
        t = traced[lab]["trace"]
        colour = cmap(k / max(1, len(labels) - 1))
        a.plot(t["step"], _positive(t["ede"]), color=colour, lw=1.2, label=lab)
        b.plot(t["step"], _positive(t["ymm"]), color=colour, lw=1.2, label=lab)
    a.set(title="(a) EDE", xlabel="step", ylabel="EDE [px]", yscale="log")
    b.set(title="(b) YMM of Ĵ", xlabel="step", ylabel="YMM", yscale="log")
    _log_limits(b, [_positive(traced[lab]["trace"]["ymm"]) for lab in labels])
    if labels:
        a.legend(fontsize=6)
    seed = next(iter(traced.values()))["seed"] if traced else 0
    fig.suptitle(f"{title} (seed {seed})", fontsize=10)
    return save_small(fig, path)


def steps_bar_figure(
    title: str,
    labels: Sequence[str],
    medians: Sequence[float],
    p90: Sequence[float],
    path: pathlib.Path,
) -> pathlib.Path:
    """Median (bar) and p90 (tick) steps to ε per variant, over all seeds."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3))
    x = np.arange(len(labels))
    ax.bar(x, medians, color="#8fb3d9", label="median")
    ax.scatter(x, p90, marker="_", s=300, color="k", label="p90")
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=7)
    ax.set(ylabel="steps to ε", title=title)
    finite = [v for v in list(medians) + list(p90) if math.isfinite(v)]
    if finite:
        ax.set_ylim(0, max(finite) * 1.1)
    ax.legend(fontsize=7)
    return save_small(fig, path)
