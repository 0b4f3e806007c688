"""``ddpmi bench sim``: physics real-time factor, render and tracking cost, closed-loop rates.

``--json`` prints one object::

    {"machine", "load_avg", "physics_rtf": {scene: {robot: x}}, "render_ms": {"320x240": {...},
     "640x480": {...}}, "track_ms": {...}, "headless_steps_per_s": {robot: x},
     "rendered_steps_per_s": {robot: x}, "targets": {...}, ["closed_loop": {scene: {robot: ...}}]}

* ``physics_rtf``: simulated seconds per CPU second (``time.process_time``, robust under load)
  while the arm streams random servo goals; physics only.
* ``render_ms``: wall time of one ``camera.read()`` (scene update + render + read-back),
  min and median, and the median CPU time of this process per frame (llvmpipe's threads
  included; robust under load); ``track_ms``: one ``MarkerTracker.track`` (windowed steady
  state) and the first, full-frame acquisition.
* ``headless_steps_per_s``: DD-PMI (``app.control``) on ground-truth points (with the scene's
  pixel noise) + servo + one control period of physics, wall clock;
  ``rendered_steps_per_s``: the same with render + track; ``*_per_cpu_s``: per CPU second.
* ``--demo`` adds the sanity demonstration: DD-PMI on ground-truth points towards a sampled
  target in every scene for both robots (steps to EDE < 1 px, contact on the way).

Targets on the 2-core box: render + track <= 12 ms at 320 x 240; headless >= 200
control steps/s. Other processes share the machine: the figures are noisy, ``load_avg`` says how.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time

import numpy as np

import sim
from app.backend.cli.args import parse
from app.bench.output import finish
from app.interfaces.robots import ROBOTS
from sim import SimWorld, list_scenes

STEP_MAX = {"cm3": (0.0001, 0.0001, 0.03), "endowrist5": (0.03, 0.03, 0.03)}
"""Per-step bound Δθmax of the closed loops (cable m / rad)."""


@dataclasses.dataclass(frozen=True)
class SimBenchConfig:
    """Options of ``ddpmi bench sim``."""

    json: bool = False
    """Print one JSON object (otherwise a short report)."""
    quick: bool = False
    """Fewer frames and steps (about a quarter of the time)."""
    demo: bool = False
    """Also run DD-PMI to a sampled target in every scene for both robots."""
    demo_seeds: int = 3
    """Targets (seeds) per scene and robot in ``--demo``."""
    seed: int = 0
    """Seed of worlds, targets and random commands."""


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, GL {sim.GL_BACKEND}"


def _ready(scene: str, robot: str, **kwargs) -> SimWorld:
    world = SimWorld(scene, robot=robot, **kwargs)
    world.arm.enable()
    world.arm.home()
    return world


def physics_rtf(scene: str, robot: str, sim_s: float, seed: int) -> float:
    """Simulated seconds per CPU second with random servo goals (physics and arm only)."""
    world = _ready(scene, robot, seed=seed, render=False)
    rng = np.random.default_rng(seed)
    arm, period = world.arm, world.control_period_s
    lo, hi, thr = world.inputs.sample_lower, world.inputs.sample_upper, world.inputs.jump_threshold
    goal, cpu, t0 = rng.uniform(lo, hi), 0.0, world.sim_time_s
    while world.sim_time_s - t0 < sim_s:
        q = arm.setpoint_js().position
        arm.servo_jp(q + np.clip(goal - q, -0.5 * thr, 0.5 * thr))
        c0 = time.process_time()
        arm.advance(period)
        cpu += time.process_time() - c0
        if rng.random() < 0.05:
            goal = rng.uniform(lo, hi)
    world.close()
    return (world.sim_time_s - t0) / max(cpu, 1e-9)


def _stats(ms: list[float]) -> dict[str, float]:
    return {"min": round(float(np.min(ms)), 3), "median": round(float(np.median(ms)), 3)}


def render_and_track(resolution: tuple[int, int], frames: int, seed: int) -> tuple[dict, dict]:
    """``render_ms`` and ``track_ms`` statistics at one resolution (cm3, free scene, moving)."""
    from app.backend.tracking import MarkerTracker

    world = _ready("free", "cm3", seed=seed, resolution=resolution)
    tracker = MarkerTracker.from_specs(world.markers)
    cam, arm = world.camera, world.arm
    frame = None
    while frame is None:
        frame = cam.read()
    t0 = time.perf_counter()
    tracker.track(frame)
    acquire_ms = (time.perf_counter() - t0) * 1e3
    render, track, cpu = [], [], []
    q = arm.setpoint_js().position
    for k in range(frames):
        arm.servo_jp(q + np.array([0.0004 * np.sin(k / 8), -0.0004 * np.sin(k / 8), 0.0]))
        arm.advance(world.control_period_s)
        c0, t0 = time.process_time(), time.perf_counter()
        frame = cam.read()
        t1 = time.perf_counter()
        cpu.append((time.process_time() - c0) * 1e3)
        if frame is None:
            continue
        tracker.track(frame)
        render.append((t1 - t0) * 1e3)
        track.append((time.perf_counter() - t1) * 1e3)
    world.close()
    render_stats = {**_stats(render), "cpu_median": round(float(np.median(cpu)), 3)}
    return render_stats, {**_stats(track), "first_acquire": round(acquire_ms, 3)}


def _controller(world: SimWorld):
    from app.control import DDPMIController, Overlay, robust_config

    lim = world.arm.joint_limits
    return DDPMIController(
        robust_config(3, STEP_MAX[world.robot]), Overlay(), 3, (lim.lower, lim.upper)
    )


def closed_loop_rate(robot: str, steps: int, rendered: bool, seed: int) -> tuple[float, float]:
    """Control steps per wall second and per CPU second (this process, incl. llvmpipe threads):
    features -> DD-PMI -> servo_jp -> one period of physics."""
    from app.backend.tracking import MarkerTracker

    world = _ready("free", robot, seed=seed, render=rendered)
    rng = np.random.default_rng(seed)
    goals = [np.array(world.sample_target(rng)) for _ in range(3)]
    arm, tip = world.arm, list(world.feature_indices("tip"))
    ctrl = _controller(world)
    tracker = MarkerTracker.from_specs([world.markers[i] for i in tip]) if rendered else None
    g = 0
    ctrl.set_goal(goals[g])
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        if rendered:
            frame = world.camera.read()
            result = tracker.track(frame) if frame is not None else None
            pts = result.points if result is not None else np.full((1, 2), np.nan)
        else:
            pts = world.noisy_points(rng)[tip]
        out = ctrl.step(arm.measured_js().position, pts, theta_reference=arm.setpoint_js().position)
        if out.status == "converged":  # keep the loop working: next goal
            g = (g + 1) % len(goals)
            ctrl.set_goal(goals[g])
        arm.servo_jp(arm.setpoint_js().position + out.dtheta)
        arm.advance(world.control_period_s)
    rate = steps / (time.perf_counter() - t0), steps / max(time.process_time() - c0, 1e-9)
    world.close()
    return rate


def demo(scene: str, robot: str, seed: int, max_steps: int = 900) -> dict:
    """DD-PMI on ground-truth points towards a sampled target; steps to EDE < 1 px."""
    world = _ready(scene, robot, seed=seed, render=False)
    target = np.array(world.sample_target(np.random.default_rng(seed + 3)))
    arm, tip = world.arm, list(world.feature_indices("tip"))
    ctrl = _controller(world)
    ctrl.set_goal(target)
    touched, ede, k = False, float("nan"), 0
    start = world.true_points()[tip][0]
    for k in range(max_steps):  # noqa: B007 - k is reported
        pts = world.true_points()[tip]
        ede = float(np.linalg.norm(pts[0] - target))
        out = ctrl.step(arm.measured_js().position, pts, theta_reference=arm.setpoint_js().position)
        if out.status == "converged" and ede < 1.0:
            break
        arm.servo_jp(arm.setpoint_js().position + out.dtheta)
        arm.advance(world.control_period_s)
        touched |= world.contact()
    world.close()
    return {
        "reached": ede < 1.0,
        "steps": k,
        "ede_px": round(ede, 3),
        "start_distance_px": round(float(np.linalg.norm(start - target)), 1),
        "contact_on_the_way": bool(touched),
    }


def _demo_runs(scene: str, robot: str, cfg: SimBenchConfig) -> dict:
    runs = [demo(scene, robot, cfg.seed + k) for k in range(cfg.demo_seeds)]
    return {"reached": f"{sum(r['reached'] for r in runs)}/{len(runs)}", "runs": runs}


def run(cfg: SimBenchConfig) -> dict:
    """Every measurement; returns the JSON-ready result."""
    sim_s, frames, steps = (1.0, 20, 150) if cfg.quick else (4.0, 80, 600)
    rtf = {
        s: {r: round(physics_rtf(s, r, sim_s, cfg.seed), 1) for r in ROBOTS} for s in list_scenes()
    }
    render_ms, track_ms = {}, {}
    for res in ((320, 240), (640, 480)):
        key = f"{res[0]}x{res[1]}"
        render_ms[key], track_ms[key] = render_and_track(res, frames, cfg.seed)
    headless_both = {r: closed_loop_rate(r, steps, False, cfg.seed) for r in ROBOTS}
    rendered_both = {r: closed_loop_rate(r, steps // 3, True, cfg.seed) for r in ROBOTS}
    headless = {r: round(x[0], 1) for r, x in headless_both.items()}
    rendered = {r: round(x[0], 1) for r, x in rendered_both.items()}
    rt_320 = render_ms["320x240"]["median"] + track_ms["320x240"]["median"]
    out = {
        "machine": _machine(),
        "load_avg": [round(x, 2) for x in os.getloadavg()],
        "physics_rtf": rtf,
        "render_ms": render_ms,
        "track_ms": track_ms,
        "headless_steps_per_s": headless,
        "rendered_steps_per_s": rendered,
        "headless_steps_per_cpu_s": {r: round(x[1], 1) for r, x in headless_both.items()},
        "rendered_steps_per_cpu_s": {r: round(x[1], 1) for r, x in rendered_both.items()},
        "targets": {
            "render_plus_track_ms_320x240": round(rt_320, 3),
            "render_plus_track_le_12ms": rt_320 <= 12.0,
            "headless_ge_200_steps_per_s": min(headless.values()) >= 200.0,
        },
    }
    if cfg.demo:
        out["closed_loop"] = {s: {r: _demo_runs(s, r, cfg) for r in ROBOTS} for s in list_scenes()}
    return out


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi bench sim``."""
    cfg = parse(SimBenchConfig, argv, "ddpmi bench sim")
    return finish(run(cfg), cfg.json, _print)


def _print(result: dict) -> None:
    print(result["machine"], "load", result["load_avg"])
    for scene, per in result["physics_rtf"].items():
        print(f"physics RTF {scene:18s} " + "  ".join(f"{r} {x:6.1f}x" for r, x in per.items()))
    for key in result["render_ms"]:
        print(f"{key}: render {result['render_ms'][key]} ms, track {result['track_ms'][key]} ms")
    print(
        f"headless steps/s {result['headless_steps_per_s']}, rendered {result['rendered_steps_per_s']}"
    )
    print(f"targets {result['targets']}")
    for scene, per in result.get("closed_loop", {}).items():
        for robot, r in per.items():
            steps = [x["steps"] for x in r["runs"] if x["reached"]]
            print(f"demo {scene:18s} {robot:10s} reached {r['reached']}, steps {steps}")
