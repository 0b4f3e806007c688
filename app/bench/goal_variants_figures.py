"""Figures of ``ddpmi bench beyond`` (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

Row = dict[str, Any]
COLOURS = {"paper": "tab:blue", "ddpmi": "tab:orange", "static": "tab:blue", "dynamic": "tab:green"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ede_traces(out: pathlib.Path, rows: list[Row], exp: str, name: str, title: str) -> str | None:
    rs = [r for r in rows if r["experiment"] == exp and r.get("ede_trace")]
    if not rs:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    seen = set()
    for r in rs:
        y = np.array([np.nan if v is None else v for v in r["ede_trace"]], float)
        label = r["method"] if r["method"] not in seen else None
        seen.add(r["method"])
        ax.semilogy(
            np.arange(len(y)) * 5, y, color=COLOURS[r["method"]], lw=0.9, alpha=0.7, label=label
        )
    eps = rs[0].get("eps")
    if eps:
        ax.axhline(eps, color="k", ls="--", lw=0.8, label=f"ε = {eps:g}")
    ax.set(xlabel="control step", ylabel=f"EDE ({rs[0].get('unit', '')})", title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _sensor_bars(out: pathlib.Path, rows: list[Row]) -> str | None:
    rs = [r for r in rows if r["experiment"] == "sensors"]
    if not rs:
        return None
    plt = _plt()
    cells = sorted({(r["robot"], r["method"]) for r in rs})
    feedbacks = ("camera", "em", "fbg")
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    width = 0.25
    for j, fb in enumerate(feedbacks):
        med, labels = [], []
        for robot, method in cells:
            sel = [r for r in rs if (r["robot"], r["method"], r["variant"]) == (robot, method, fb)]
            ok = [r["steps"] for r in sel if r.get("converged")]
            med.append(float(np.median(ok)) if ok else 0.0)
            labels.append(f"{len(ok)}/{len(sel)}")
        x = np.arange(len(cells)) + (j - 1) * width
        bars = ax.bar(x, med, width, label=fb)
        for b, lab in zip(bars, labels, strict=True):
            ax.text(
                b.get_x() + b.get_width() / 2,
                b.get_height(),
                lab,
                ha="center",
                va="bottom",
                fontsize=7,
            )
    ax.set_xticks(np.arange(len(cells)), [f"{r}\n{m}" for r, m in cells])
    ax.set(ylabel="steps to ε (median, converged runs)", title="camera (px) vs EM / FBG (mm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sensors_steps.png", dpi=110)
    plt.close(fig)
    return "sensors_steps.png"


def _first_pair(rows: list[Row], robot: str, method: str) -> dict[str, Row]:
    """The static and dynamic path runs of the first seed where both followed the path."""
    by_seed: dict[int, dict[str, Row]] = {}
    for r in rows:
        if (r["experiment"], r.get("robot"), r.get("method")) == ("paths", robot, method):
            if r.get("phase") == "done" and r.get("trace"):
                by_seed.setdefault(r["seed"], {})[r["variant"]] = r
    for seed in sorted(by_seed):
        if len(by_seed[seed]) == 2:
            return by_seed[seed]
    return {}


def _paths(out: pathlib.Path, rows: list[Row]) -> list[str]:
    plt = _plt()
    names = []
    for robot in ("endowrist5", "cm3"):
        pair = _first_pair(rows, robot, "ddpmi") or _first_pair(rows, robot, "paper")
        if not pair:
            continue
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9.0, 3.8))
        for variant, r in sorted(pair.items()):
            t = np.array(r["trace"], float)
            if variant == "static":
                ax.plot(t[:, 3], t[:, 4], "k--", lw=0.8, label="path Γd(t)")
            ax.plot(t[:, 1], t[:, 2], color=COLOURS[variant], lw=1.0, label=f"tip, {variant}")
            err = np.hypot(t[:, 1] - t[:, 3], t[:, 2] - t[:, 4])
            tr = r["tracking"]
            ax2.plot(
                t[:, 0] - t[0, 0],
                err,
                color=COLOURS[variant],
                label=f"{variant}: RMS {tr['rms']:.2f}, max {tr['max']:.2f} px",
            )
        ax.invert_yaxis()
        ax.set(
            xlabel="u (px)",
            ylabel="v (px)",
            aspect="equal",
            title=f"{robot}, {r['method']}, seed {r['seed']}",
        )
        ax2.set(xlabel="time on the path (s)", ylabel="‖tip − Γd(t)‖ (px)", title="tracking error")
        ax.legend(fontsize=7)
        ax2.legend(fontsize=7)
        fig.tight_layout()
        name = f"paths_{robot}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    return names


def _noise(out: pathlib.Path, rows: list[Row]) -> str | None:
    rs = [r for r in rows if r["experiment"] == "noise"]
    if not rs:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 3.4))
    for robot in sorted({r["robot"] for r in rs}):
        sig = sorted({r["sensor_noise_mm"] for r in rs if r["robot"] == robot})
        rate = [
            np.mean(
                [
                    bool(r.get("converged"))
                    for r in rs
                    if r["robot"] == robot and r["sensor_noise_mm"] == s
                ]
            )
            for s in sig
        ]
        ax.plot(sig, rate, "o-", label=robot)
    ax.set(
        xscale="log",
        xlabel="EM jitter σ per axis (mm)",
        ylabel="converged fraction",
        ylim=(-0.05, 1.05),
        title="EM feedback vs sensor noise (ddpmi)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "em_noise.png", dpi=110)
    plt.close(fig)
    return "em_noise.png"


def write_figures(out: pathlib.Path, rows: list[Row]) -> list[str]:
    """Every figure the rows allow; returns their file names (relative to ``out``)."""
    names = [
        _ede_traces(out, rows, "s_shape", "s_shape_ede.png", "S-shape goals, cm3"),
        _ede_traces(out, rows, "mixed", "mixed_ede.png", "tip-and-bend goals"),
        _sensor_bars(out, rows),
        _noise(out, rows),
        *_paths(out, rows),
    ]
    return [n for n in names if n is not None and not (isinstance(n, float) and math.isnan(n))]
