"""``ddpmi bench step``: the cost of one whole DD-PMI controller step, per QP backend.

A case runs :meth:`DDPMIController.step` (filter + Broyden + constrained step) in closed loop
on a synthetic linear plant with noisy features, joint limits, a step box and two
joint-space inequalities, and times every call with ``perf_counter_ns``. The loop keeps the
goal moving so the controller never settles into the cheap ``converged`` branch.

``--json`` prints one object:
``{"machine": ..., "cases": [{"N", "n", "backend", "median_us", "p99_us"}, ...],
"default_backend": ...}``.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time

import numpy as np

from app.backend.cli.args import parse
from app.bench.output import finish
from app.control.config import ControllerConfig, QPBackend, paper_config
from app.control.controller import DDPMIController
from app.control.features import Overlay


@dataclasses.dataclass(frozen=True)
class StepBenchConfig:
    """Options of ``ddpmi bench step``."""

    json: bool = False
    """Print one JSON object (otherwise a table)."""
    steps: int = 4000
    """Timed controller steps per case."""
    warmup: int = 300
    """Untimed steps before timing, per case."""
    seed: int = 0
    """Random seed of the synthetic plant and noise."""


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, " + (
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )


def time_case(N: int, n: int, backend: QPBackend, steps: int, warmup: int, seed: int) -> np.ndarray:
    """Per-step wall times (µs) of a controller on a noisy linear plant.

    Args:
        N: feature dimension (even: N/2 overlay points).
        n: number of joints.
        backend: QP backend.
        steps: timed steps.
        warmup: untimed steps first.
        seed: random seed.
    """
    rng = np.random.default_rng(seed)
    A = rng.normal(0.0, 200.0, size=(N, n))  # px per joint unit
    p0 = rng.uniform(100.0, 500.0, size=N)
    cfg: ControllerConfig = dataclasses.replace(paper_config(n, [0.05] * n), qp_backend=backend)
    ctrl = DDPMIController(cfg, Overlay(N // 2), n, limits=(np.full(n, -1.0), np.full(n, 1.0)))
    G = rng.normal(size=(2, n))
    ctrl.set_joint_constraints(G, np.full(2, 0.04))
    theta = np.zeros(n)
    times = np.empty(steps)
    for k in range(warmup + steps):
        if k % 40 == 0:  # a new goal now and then: the loop keeps working
            ctrl.set_goal(p0 + A @ rng.uniform(-0.5, 0.5, n))
        points = (p0 + A @ theta + rng.normal(0.0, 0.3, N)).reshape(-1, 2)
        t0 = time.perf_counter_ns()
        out = ctrl.step(theta, points, theta_reference=theta)
        t1 = time.perf_counter_ns()
        theta = theta + out.dtheta
        if k >= warmup:
            times[k - warmup] = (t1 - t0) / 1e3
    return times


def run(cfg: StepBenchConfig) -> dict:
    """All cases; returns the JSON-ready result."""
    cases = []
    for N, n in ((2, 3), (6, 4)):
        for backend in ("daqp", "piqp"):
            t = time_case(N, n, backend, cfg.steps, cfg.warmup, cfg.seed)
            cases.append(
                {
                    "N": N,
                    "n": n,
                    "backend": backend,
                    "median_us": round(float(np.median(t)), 2),
                    "p99_us": round(float(np.percentile(t, 99)), 2),
                }
            )
    return {"machine": _machine(), "cases": cases, "default_backend": ControllerConfig().qp_backend}


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi bench step``."""
    cfg = parse(StepBenchConfig, argv, "ddpmi bench step")
    return finish(run(cfg), cfg.json, _print)


def _print(result: dict) -> None:
    print(result["machine"])
    for c in result["cases"]:
        print(
            f"N={c['N']} n={c['n']} {c['backend']:>5}: median {c['median_us']:7.2f} µs, "
            f"p99 {c['p99_us']:7.2f} µs"
        )
    print(f"default backend: {result['default_backend']}")
