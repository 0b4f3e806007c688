"""``ddpmi bench reach``: time to target in seconds, the figure an operator feels.

A real console (real-time simulator, engine loop, API and GUI servers; no recording) on each
robot and scene: Enable + home, then a series of targets, each set the way a click sets it
(``SetTarget`` through the engine's command queue) from where the last one converged. The
figure is the wall time from that command to the loop's CONVERGED, per target; a target that
does not converge within ``--timeout-s`` counts as not converged (its time is not in the
median), and so does one the sampler found no candidate for from where the robot stands
(``end_states`` "no target"; the next starts from home). The first target of a session
includes Ĵ(0)'s probing; the rest reuse what was learnt. Targets are sampled from the seed,
reachable by construction (in an obstructed scene with the obstacle between the tip and the
target).
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import time
from typing import Any

import numpy as np

from app.backend.cli.args import parse
from app.backend.session.presets import DEFAULT_METHOD
from app.bench.output import finish


@dataclasses.dataclass(frozen=True)
class ReachConfig:
    """Options of ``ddpmi bench reach``."""

    json: bool = False
    """Print one JSON object (otherwise a table)."""
    robots: tuple[str, ...] = ("endowrist5", "cm3")
    """Robots to run."""
    scenes: tuple[str, ...] = ("free", "rigid_flat")
    """Scenes: free space and one obstructed scene."""
    control_hz: tuple[float, ...] = (0.0,)
    """Control rates to compare, Hz; 0: the console's default."""
    targets: int = 5
    """Targets per robot, scene and rate."""
    timeout_s: float = 30.0
    """A target not converged after this long counts as not converged, s."""
    step_scale: tuple[float, ...] = (1.0,)
    """Factors on the preset's per-step bounds to compare (`ddpmi console --step-scale`)."""
    seed: int = 0
    """Seed of the session and of the sampled targets."""


def _median(xs: list[float]) -> float | None:
    return round(statistics.median(xs), 2) if xs else None


def _wait_converged(engine: Any, timeout_s: float) -> tuple[float | None, str]:
    """Seconds until CONVERGED (None on timeout or a stop), and the final state."""
    from app.backend.engine.telemetry import EngineState

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        state = engine.state
        if state is EngineState.CONVERGED:
            return time.monotonic() - t0, state.value
        if state in (EngineState.PAUSED, EngineState.FAULT, EngineState.DISABLED):
            return None, state.value
        time.sleep(0.005)
    return None, engine.state.value


def run_case(
    robot: str, scene: str, hz: float, cfg: ReachConfig, step_scale: float = 1.0
) -> dict[str, Any]:
    """One console session: the time to each of ``cfg.targets`` targets."""
    from app.backend.engine import EngineConfig
    from app.backend.engine import commands as c
    from app.backend.engine.config import CONSOLE_CONTROL_HZ
    from app.bench.progress import note
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp
    from sim.targets import TargetError

    engine_cfg = EngineConfig(control_hz=CONSOLE_CONTROL_HZ if hz <= 0 else hz)
    app = ConsoleApp(
        ConsoleConfig(
            robot=robot,  # type: ignore[arg-type]
            scene=scene,
            seed=cfg.seed,
            port=0,
            api_port=0,
            record=False,
            engine=engine_cfg,
            step_scale=step_scale,
        )
    )
    times: list[float | None] = []
    steps: list[int] = []
    ends: list[str] = []
    app.start()
    try:
        engine = app.engine
        assert engine is not None
        world = engine.parts.world
        rng = np.random.default_rng([cfg.seed, 31])
        src = "bench"

        def ok(cmd: c.Command) -> None:
            res = engine.submit_wait(cmd, timeout_s=30.0)
            if not res.ok:
                raise RuntimeError(f"bench reach: {type(cmd).__name__}: {res.message}")

        ok(c.Enable(home=True, source=src))
        running = False

        def restart_from_home() -> None:  # the next target starts from a stopped, homed session
            nonlocal running
            if running:
                ok(c.Stop(source=src))
            ok(c.Enable(home=True, source=src))
            running = False

        for _ in range(cfg.targets):
            try:
                u, v = world.sample_target(rng)
            except TargetError as exc:  # no candidate from this pose: count it, go on from home
                note(f"bench reach: {robot}/{scene}: {exc}")
                times.append(None)
                steps.append(0)
                ends.append("no target")
                restart_from_home()
                continue
            step0 = engine.snapshot(events=0).latest
            first = step0.step if step0 is not None else 0
            t0 = time.monotonic()
            ok(c.SetTarget(u=float(u), v=float(v), source=src))
            if not running:
                ok(c.Start(source=src))
                running = True
            dt, end = _wait_converged(engine, cfg.timeout_s)
            if dt is not None:
                dt = time.monotonic() - t0
            last = engine.snapshot(events=0).latest
            times.append(None if dt is None else round(dt, 3))
            steps.append((last.step if last is not None else 0) - first)
            ends.append(end)
            if dt is None:
                restart_from_home()
        loop_hz = engine.snapshot(events=0).latest
        measured_hz = round(float(loop_hz.loop_hz), 1) if loop_hz is not None else None
        period_s = engine.period_s
    finally:
        app.stop()
    done = [t for t in times if t is not None]
    return {
        "robot": robot,
        "scene": scene,
        "control_hz": round(1.0 / period_s, 2),
        "step_scale": step_scale,
        "loop_hz": measured_hz,
        "targets": len(times),
        "converged": len(done),
        "time_to_target_s_median": _median(done),
        "time_to_target_s_median_after_first": _median([t for t in times[1:] if t is not None]),
        "time_to_target_s": times,
        "steps": steps,
        "end_states": ends,
    }


def run(cfg: ReachConfig) -> dict[str, Any]:
    """Every robot x scene x rate; returns the figures."""
    from app.bench.progress import note, track
    from app.bench.step import _machine

    load_before = os.getloadavg()
    cases = [
        (r, s, hz, k)
        for r in cfg.robots
        for s in cfg.scenes
        for hz in cfg.control_hz
        for k in cfg.step_scale
    ]
    rows = []
    for robot, scene, hz, k in track(cases, "reach", unit="case"):
        row = run_case(robot, scene, hz, cfg, k)
        rows.append(row)
        note(
            f"{robot} {scene} {row['control_hz']} Hz x{k}: median"
            f" {row['time_to_target_s_median']} s"
            f" ({row['converged']}/{row['targets']} converged)"
        )
    return {
        "method": DEFAULT_METHOD,
        "cases": rows,
        "seed": cfg.seed,
        "load_average": [round(x, 2) for x in (*load_before, *os.getloadavg())],
        "machine": _machine(),
    }


def _print(result: dict[str, Any]) -> None:
    print(f"time to target (click -> CONVERGED), {result['machine']}")
    print(
        f"{'robot':11s} {'scene':11s} {'Hz':>5s} {'x':>4s} {'median s':>9s} {'conv':>6s}  per target"
    )
    for r in result["cases"]:
        per = ", ".join("-" if t is None else f"{t:.1f}" for t in r["time_to_target_s"])
        print(
            f"{r['robot']:11s} {r['scene']:11s} {r['control_hz']:5.0f} {r['step_scale']:4.1f} "
            f"{r['time_to_target_s_median']!s:>9s} {r['converged']:>3d}/{r['targets']:<2d}  {per}"
        )


def main(argv: list[str]) -> int:
    """Parse ``argv``, run the benchmark, print the figures."""
    from sim import SceneError

    cfg = parse(ReachConfig, argv, "ddpmi bench reach", __doc__)
    if cfg.targets < 1 or cfg.timeout_s <= 0:
        print("ddpmi bench reach: --targets must be >= 1 and --timeout-s > 0", file=sys.stderr)
        return 2
    try:
        figures = run(cfg)
    except (SceneError, FileNotFoundError) as exc:  # a malformed or missing scene: say which
        print(f"ddpmi bench reach: {exc}", file=sys.stderr)
        return 2
    return finish(figures, cfg.json, _print)
