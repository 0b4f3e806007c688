"""Headless sessions: build, enable, set the goal, run until converged or out of steps.

This is what ``ddpmi run`` and the benchmark battery call. The result dictionary is the
``ddpmi run --json`` contract (its keys and types do not change).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from app.backend.cameras.events import CameraError
from app.backend.crtk.session import CrtkSessionConfig
from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState, Phase, StepRecord
from app.backend.session.factory import build_parts
from app.backend.session.goal_options import (
    GoalOptionError,
    option_goal_command,
    option_goal_result,
)
from app.backend.session.presets import (
    DEFAULT_METHOD,
    SIM_ONLY,
    MethodName,
    controller_factory,
    method_config,
)
from app.backend.session.reachable_goal import (
    Pixel,
    TargetCheck,
    UnreachableSample,
    reachable_target,
    target_rng,
)
from app.backend.session.video import VideoOptions
from app.control.phase_scoring import intervals_from_flags
from app.interfaces.robots import RobotName

SOURCE = "cli"


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One headless session (the options of ``ddpmi run``)."""

    robot: RobotName = "endowrist5"
    """Which manipulator."""
    scene: str = "free"
    """Built-in scene name or path to a scene .toml file."""
    target: str | None = None
    """Overlay goal: ``U,V`` in px, or ``random`` (a reachable target sampled from the seed)."""
    check_target: bool = True
    """With ``--target random``: keep only a target the oracle (true Jacobian) reaches from
    the start, drawing the next candidate otherwise (one oracle run, a few seconds;
    ``--no-check-target``: the first candidate as it is)."""
    radius: float | None = None
    """Shape goal: radius of curvature 1/κd, px (the paper uses 300)."""
    method: MethodName = DEFAULT_METHOD
    """Controller: ddpmi (our default), paper (the paper's configuration), or a baseline:
    yip2014 (Yip & Camarillo), oracle (true Jacobian, sim only), pmd (nominal model + true
    camera, sim only)."""
    arm: Literal["sim", "crtk"] = "sim"
    """``sim``: the embedded MuJoCo robot; ``crtk``: a (simulated or real) dVRK over CRTK."""
    seed: int = 0
    """Random seed: camera perturbation, noise, sampled target."""
    max_steps: int = 1500
    """Control steps before giving up."""
    record: str | None = None
    """Write the session to this recording directory."""
    render: bool = True
    """Close the loop through the rendered camera and the tracker (``--no-render``: ground truth)."""
    json: bool = False
    """Print one JSON object on stdout."""
    shape: Literal["c", "s", "mixed"] = "c"
    """Shape goal: ``c`` (the paper's one radius, ``--radius``), ``s`` (S-shape, ``--radii``),
    ``mixed`` (tip and bend at once: ``--target random``; ``--target U,V --radius R`` is
    mixed without it)."""
    radii: str | None = None
    """S-shape goal: ``R1,R2`` signed radii px of the two segments (opposite signs: an S), or
    ``random`` (a reachable pair); EDE in 1/kpx."""
    curvature_weight: float | None = None
    """Mixed goal: weight w, px of tip error per 1/kpx of curvature (None: 2)."""
    feedback: Literal["camera", "em", "fbg"] = "camera"
    """Feature source: ``camera``, or a simulated 3-D sensor in its own frame, EDE in mm:
    ``em`` (EM tracker) or ``fbg`` (shape fibre); goal ``--target X,Y,Z`` (mm) or ``random``."""
    sensor_noise_mm: float | None = None
    """With ``--feedback em|fbg``: the sensor's noise, mm (EM per-axis σ, default 0.05; FBG σ
    at the tip, default 0.1)."""
    path: str | None = None
    """Follow a moving target: a ``.csv``/``.json`` path file (app/backend/goals/paths.py), or
    ``circle`` / ``circle:R,T`` (R px, T s) inside the tip's workspace; RMS/max error reported."""
    dynamic: bool = True
    """With ``--path``: the dynamic Broyden variant with feed-forward (``--no-dynamic``: the
    static loop, goal moved each step)."""
    eps: float | None = None
    """Convergence threshold ε in the goal's EDE unit (None: 1 px, 0.5 /kpx, 0.25 mm)."""
    crtk: CrtkSessionConfig = dataclasses.field(default_factory=CrtkSessionConfig)
    """With ``--arm crtk``: namespace, transport (ros1 | rosbridge), joint map, camera topic."""
    camera: str = "auto"
    """Frames from ``sim`` (the simulator's camera), ``ros[:<topic>]`` or ``opencv:<spec>``
    (device index, device path, video file, RTSP/HTTP URL); ``auto``: sim, or the CRTK
    camera topic with ``--arm crtk``."""
    tracker: Literal["auto", "markers", "lk"] = "auto"
    """``markers`` (colour bands), ``lk`` (Lucas-Kanade on feature points) or ``auto``
    (markers on the simulator's banded instrument, else LK)."""
    points: str | None = None
    """LK feature points ``"u,v;u,v;..."`` px, base to tip (the last is the tip); None on the
    simulator: its true points at start."""
    appearance: Literal["auto", "markers", "metal"] = "auto"
    """Simulated instrument look: colour ``markers``, bare ``metal`` (LK), or ``auto``
    (metal with ``--tracker lk``)."""

    def video(self) -> VideoOptions:
        """The camera and tracker options."""
        return VideoOptions(
            camera=self.camera, tracker=self.tracker, points=self.points, appearance=self.appearance
        )


class RunError(ValueError):
    """Bad run arguments (exit code 2)."""


def parse_target(text: str) -> tuple[float, float] | Literal["random"]:
    """``"U,V"`` -> (u, v) px, or ``"random"``."""
    if text.strip().lower() == "random":
        return "random"
    parts = text.split(",")
    try:
        u, v = (float(p) for p in parts)
    except ValueError:
        raise RunError(f"--target must be U,V in px or 'random', got {text!r}") from None
    if not (np.isfinite(u) and np.isfinite(v)):
        raise RunError(f"--target must be finite, got {text!r}")
    return u, v


def _goal_command(cfg: RunConfig, engine: SessionEngine) -> c.Command:
    if (cfg.target is None) == (cfg.radius is None):
        raise RunError(
            "give exactly one goal: --target U,V | --target random | --radius PX"
            " (both at once: --shape mixed)"
        )
    world = engine.parts.world
    if cfg.radius is not None:
        return c.SetCurvature(radius_px=float(cfg.radius), source=SOURCE)
    target = parse_target(cfg.target or "")
    if target == "random":
        if world is None:
            raise RunError(
                "--target random needs the simulator (--arm sim) to know what is reachable"
            )
        u, v = random_target(
            cfg.robot,
            cfg.scene,
            cfg.seed,
            world,
            check=cfg.check_target,
            video=cfg.video(),
        )
        return c.SetTarget(u=float(u), v=float(v), source=SOURCE)
    return c.SetTarget(u=target[0], v=target[1], source=SOURCE)


def random_target(
    robot: str,
    scene: str,
    seed: int,
    world: Any,
    *,
    check: bool = True,
    reaches: Callable[[Pixel], bool] | None = None,
    video: VideoOptions | None = None,
) -> Pixel:
    """The ``--target random`` of this seed: the first candidate of the seed's stream that
    the oracle reaches (:mod:`app.backend.session.reachable_goal`), or with ``check=False``
    the first candidate. ``reaches`` replaces the oracle run that checks a candidate (the
    battery keeps the run it makes as its oracle row). ``video``: the session's camera and
    tracker, so that the oracle steers the same points (with LK on the simulator, the surface
    LK follows: :meth:`sim.SimWorld.track_surface`).

    Raises:
        RunError: the oracle reached none of the candidates.
    """
    from sim.targets import TargetError

    rng = target_rng(seed)

    def draw() -> Pixel:
        u, v = world.sample_target(rng)
        return float(u), float(v)

    if not check:
        return draw()
    limits = TargetCheck()

    def draw_checked() -> Pixel | None:
        try:
            return draw()
        except TargetError:
            return None  # this draw's tries found none; the next draw tries again

    def oracle_reaches(uv: Pixel) -> bool:
        probe = RunConfig(
            robot=robot,  # type: ignore[arg-type]
            scene=scene,
            seed=seed,
            target=f"{uv[0]!r},{uv[1]!r}",
            method="oracle",
            render=False,
            max_steps=limits.max_steps,
            tracker=video.tracker if video is not None else "auto",
            points=video.points if video is not None else None,
        )
        result, _ = run_session(probe, engine_config=EngineConfig(unreachable_window_s=0.0))
        return bool(result["converged"])

    try:
        return reachable_target(draw_checked, reaches or oracle_reaches, limits)
    except UnreachableSample as exc:
        raise RunError(f"--target random ({robot}/{scene}, seed {seed}): {exc}") from None


def phase_intervals(records: list[StepRecord]) -> list[dict[str, Any]]:
    """Consecutive runs of the same phase label as ``{"phase", "start", "end"}``."""
    out: list[dict[str, Any]] = []
    for r in records:
        label = r.phase.value
        if out and out[-1]["phase"] == label:
            out[-1]["end"] = r.step
        else:
            out.append({"phase": label, "start": r.step, "end": r.step})
    return [p for p in out if p["phase"] != Phase.IDLE.value]


def run_session(
    cfg: RunConfig,
    *,
    on_step: Callable[[StepRecord], None] | None = None,
    keep_records: bool = False,
    controller_config: Any = None,
    sinks: tuple[Any, ...] = (),
    engine_config: EngineConfig | None = None,
) -> tuple[dict[str, Any], list[StepRecord]]:
    """Run one headless session; returns the ``ddpmi run --json`` dict (and the records).

    ``engine_config`` (its ``method`` is replaced by ``cfg.method``) overrides the engine's
    defaults, e.g. a benchmark without the unreachable-goal watchdog.

    Raises:
        RunError: for bad arguments (unknown method, two goals, a target outside the image).
    """
    t0 = time.perf_counter()
    if cfg.method in SIM_ONLY and cfg.arm != "sim":
        raise RunError(f"--method {cfg.method} needs the simulator (--arm sim)")
    try:
        parts, factory = build_parts(
            cfg.arm,
            cfg.robot,
            cfg.scene,
            cfg.seed,
            render=cfg.render,
            crtk_config=cfg.crtk,
            feedback=cfg.feedback,
            sensor_noise_mm=cfg.sensor_noise_mm,
            video=cfg.video(),
        )
    except (ValueError, OSError, CameraError) as exc:  # bad scene, unreadable file, no camera
        raise RunError(str(exc)) from None
    n = len(parts.arm.joint_names)
    try:
        ctrl_cfg = controller_config or method_config(cfg.method, cfg.robot, n)
        if cfg.eps is not None:
            ctrl_cfg = dataclasses.replace(ctrl_cfg, eps=float(cfg.eps))
    except ValueError as exc:
        parts.close()
        raise RunError(str(exc)) from None
    eng_cfg = (
        EngineConfig(method=cfg.method)
        if engine_config is None
        else dataclasses.replace(engine_config, method=cfg.method)
    )
    engine = SessionEngine(
        parts, ctrl_cfg, eng_cfg, factory=factory, controller_factory=controller_factory(cfg.method)
    )
    for sink in sinks:
        engine.add_sink(sink)
    recorder = None
    if cfg.record:
        from app.backend.session.recording import RecordingError, attach_recorder

        try:
            recorder = attach_recorder(engine, cfg.record)
        except RecordingError as exc:
            engine.close()
            raise RunError(f"--record {cfg.record}: {exc}") from None
        if threading.current_thread() is threading.main_thread():
            from app.backend.recording import install_signal_handlers

            install_signal_handlers([recorder])  # SIGTERM / SIGINT close both files first
    records: list[StepRecord] = []
    try:
        try:
            goal = option_goal_command(cfg, engine) or _goal_command(cfg, engine)
        except GoalOptionError as exc:
            raise RunError(str(exc)) from None
        for cmd in (c.Enable(home=True, source=SOURCE), goal, c.Start(source=SOURCE)):
            res = engine.submit_wait(cmd)
            if not res.ok:
                if not isinstance(cmd, c.Enable | c.Start):
                    raise RunError(res.message)
                break
        converged_at = None
        if not parts.lockstep:
            engine.start_loop()
        for _ in range(cfg.max_steps):
            rec = _next_record(engine)
            records.append(rec)
            if on_step is not None:
                on_step(rec)
            if rec.state is EngineState.CONVERGED:
                converged_at = rec.step
                break
            if rec.state is EngineState.FAULT:
                break
        result = _result(cfg, engine, records, converged_at, time.perf_counter() - t0)
        if recorder is not None:
            from app.backend.session.recording import finish_recording

            # the manifest's ``steps`` is the session's step count (the Recorder sets it);
            # the run's own figure, steps from start to convergence, keeps its own name there
            outcome = {
                "status": "converged" if result["converged"] else "not_converged",
                **result,
                "steps_to_converge": result["steps"] if result["converged"] else None,
            }
            result["recording"] = finish_recording(recorder, outcome)
            recorder = None
    finally:
        if recorder is not None:  # an error on the way: still close the files
            recorder.close({"status": "error"})
            recorder.shutdown()
        engine.close()
    return result, (records if keep_records else [])


def _next_record(engine: SessionEngine) -> StepRecord:
    """Lockstep: run a step. Real time: wait for the loop thread's next record."""
    if engine.parts.lockstep:
        return engine.step()
    last = engine.latest
    deadline = time.monotonic() + 10 * engine.period_s + 1.0
    while time.monotonic() < deadline:
        rec = engine.latest
        if rec is not None and rec is not last:
            return rec
        time.sleep(engine.period_s / 10)
    raise TimeoutError("the control loop produced no step within its deadline")


def _result(cfg, engine, records, converged_at, wall_s) -> dict[str, Any]:
    last = records[-1] if records else None
    sim = engine.parts.world is not None
    contacts_true = (
        [list(x) for x in intervals_from_flags(bool(r.contact_true) for r in records)]
        if sim
        else []
    )
    contacts_det = [
        list(x) for x in intervals_from_flags(r.phase is Phase.CONTACT for r in records)
    ]
    final_ede = float(last.ede) if last is not None and np.isfinite(last.ede) else None
    start = records[0].step if records else 0
    return {
        "converged": converged_at is not None,
        "steps": int((converged_at - start) if converged_at is not None else len(records)),
        "final_ede_px": final_ede,
        "eps_px": float(engine.controller_config.eps),
        "robot": cfg.robot,
        "scene": cfg.scene,
        "method": cfg.method,
        "seed": int(cfg.seed),
        "phases": phase_intervals(records),
        "contacts_true": contacts_true,
        "contacts_detected": contacts_det if sim else [],
        "wall_s": round(float(wall_s), 3),
        "recording": cfg.record,
        "fault": engine.fault_reason or None,
        **option_goal_result(cfg, engine),
    }
