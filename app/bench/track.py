"""``ddpmi bench track``: Lucas-Kanade on the bare-metal simulated instrument vs the truth.

For each robot and condition the instrument moves through random joint targets (lockstep,
one rendered frame per control period) while the session's LK tracker
(:data:`app.backend.session.video.SESSION_LK`) follows the points it was given at the
start: the simulator's true projected marker points, as an operator's pick would be. A
point LK loses is counted and picked again from the truth, so tracking goes on.

The truth a point tracker follows is the surface under the pixel it was given
(:mod:`sim.surface_points`: the ray-cast hit, pinned to the link, pinned again at every
re-pick), not the centroid of the colour band there; the error against the band centroid is
given beside it (``band_*``: LK's drift plus the two points' definition gap).

Conditions: ``clean``; ``noise`` (the scene's frame drops and latency, plus Gaussian image
noise of ``--noise-grey`` grey levels); ``blur`` (a ``--blur-px`` long linear motion blur);
``occlusion`` (a grey bar, like an instrument or tissue fold, sweeping across the image).

Figures per case: error of OK points against their surface points (RMS and p95, px) and
against the band centroids (``band_rms_px``, ``band_p95_px``), loss events per 1000
point-frames, and LK time per frame (mean and p95, ms). ``--json`` prints one object
``{"machine", "frames", "cases": [{"robot", "condition", "rms_px", "p95_px", "band_rms_px",
"band_p95_px", "losses_per_1000", "ms_mean", "ms_p95", "frames"}, ...]}``.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import cv2
import numpy as np

from app.backend.cli.args import parse
from app.bench.output import finish
from app.bench.step import _machine

CONDITIONS = ("clean", "noise", "blur", "occlusion")


@dataclasses.dataclass(frozen=True)
class TrackBenchConfig:
    """Options of ``ddpmi bench track``."""

    json: bool = False
    """Print one JSON object (otherwise a table)."""
    frames: int = 300
    """Frames per robot and condition."""
    robots: tuple[str, ...] = ("endowrist5", "cm3")
    """Robots measured."""
    conditions: tuple[str, ...] = CONDITIONS
    """Conditions measured (clean, noise, blur, occlusion)."""
    noise_grey: float = 4.0
    """σ of the Gaussian image noise in the ``noise`` condition, grey levels (0..255)."""
    blur_px: int = 7
    """Length of the linear motion blur in the ``blur`` condition, px."""
    seed: int = 0
    """Seed of the camera perturbation and the motion."""


def _degrade(image: np.ndarray, condition: str, k: int, cfg: TrackBenchConfig, rng) -> np.ndarray:
    """The rendered frame as the condition makes it."""
    if condition == "noise":
        noisy = image.astype(np.float32) + rng.normal(0.0, cfg.noise_grey, image.shape)
        return np.clip(noisy, 0, 255).astype(np.uint8)
    if condition == "blur":
        kernel = np.zeros((cfg.blur_px, cfg.blur_px), np.float32)
        kernel[cfg.blur_px // 2, :] = 1.0 / cfg.blur_px
        return cv2.filter2D(image, -1, kernel)
    if condition == "occlusion":
        h, w = image.shape[:2]
        out = image.copy()
        x = int((k * 2) % (w + 40)) - 20  # 2 px per frame, left to right, then again
        out[:, max(0, x) : max(0, x + 14)] = (96, 84, 80)
        return out
    return image


def _stats(values: list[float]) -> tuple[float, float]:
    """RMS and p95 of ``values`` (NaN when empty), rounded to 1e-3."""
    arr = np.asarray(values) if values else np.array([np.nan])
    return round(float(np.sqrt(np.mean(arr**2))), 3), round(float(np.percentile(arr, 95)), 3)


def run_case(robot: str, condition: str, cfg: TrackBenchConfig) -> dict:
    """Track ``cfg.frames`` frames of one robot under one condition."""
    from app.backend.session.video import SESSION_LK
    from app.backend.tracking.lk import LucasKanadeTracker
    from app.interfaces.camera import Frame
    from app.interfaces.tracker import PointStatus
    from sim import SimWorld

    world = SimWorld("free", robot=robot, seed=cfg.seed, appearance="metal")
    rng = np.random.default_rng([cfg.seed, 5])
    try:
        arm = world.arm
        arm.enable()
        arm.home()
        arm.advance(1.0)
        lim = arm.joint_limits
        lo, hi = np.asarray(lim.lower, float), np.asarray(lim.upper, float)
        q0 = np.asarray(arm.measured_js().position, float)
        tracker = LucasKanadeTracker(len(world.markers), SESSION_LK)
        tracker.reset(world.true_points())
        tracker.track(Frame(world.camera.render_rgb()[0], -1.0, -1))  # picked on this frame
        pinned = world.pin_points(world.true_points())
        noise = world.config.noise
        delay: list[tuple[np.ndarray, np.ndarray, object]] = []
        errors, band_errors, times = [], [], []
        losses = point_frames = 0
        target = q0
        for k in range(cfg.frames):
            if k % 30 == 0:
                target = q0 + 0.35 * (rng.uniform(lo, hi) - q0)
            q = np.asarray(arm.setpoint_js().position, float)
            arm.servo_jp(q + np.clip(target - q, -0.015 * (hi - lo), 0.015 * (hi - lo)))
            arm.advance(world.control_period_s)
            image, band, state = world.camera.render_rgb()[0], world.true_points(), None
            if condition == "noise":  # the scene's latency and drops
                delay.append((image, band, world.copy_state()[0]))
                if len(delay) <= noise.latency_frames:
                    continue
                image, band, state = delay.pop(0)
                if rng.random() < noise.frame_drop_rate:
                    continue
            surface = world.surface_points(pinned, state)
            frame = Frame(_degrade(image, condition, k, cfg, rng), float(k), k)
            t0 = time.perf_counter()
            result = tracker.track(frame)
            times.append((time.perf_counter() - t0) * 1e3)
            ok = np.array([s is PointStatus.OK for s in result.status])
            point_frames += len(ok)
            both = ok & np.isfinite(surface).all(axis=1)
            errors.extend(np.linalg.norm(result.points[both] - surface[both], axis=1).tolist())
            band_errors.extend(np.linalg.norm(result.points[ok] - band[ok], axis=1).tolist())
            if not ok.all():  # lost: counted, then picked again (from the truth)
                losses += int((~ok).sum())
                pts = result.points.copy()
                pts[~ok] = band[~ok]
                tracker.reset(pts)
                tracker.track(frame)
                pinned = world.pin_points(pts, state)
    finally:
        world.close()
    ms = np.asarray(times) if times else np.array([np.nan])
    rms, p95 = _stats(errors)
    band_rms, band_p95 = _stats(band_errors)
    return {
        "robot": robot,
        "condition": condition,
        "rms_px": rms,
        "p95_px": p95,
        "band_rms_px": band_rms,
        "band_p95_px": band_p95,
        "losses_per_1000": round(1000.0 * losses / max(point_frames, 1), 2),
        "ms_mean": round(float(np.mean(ms)), 3),
        "ms_p95": round(float(np.percentile(ms, 95)), 3),
        "frames": len(times),
    }


def _table(result: dict) -> None:
    print(
        f"LK on the bare-metal instrument, {result['frames']} frames per case "
        f"({result['machine']}); error vs the surface point, then vs the band"
    )
    print(
        f"{'robot':<11} {'condition':<10} {'RMS px':>7} {'p95 px':>7} {'band RMS':>8} "
        f"{'band p95':>8} {'loss/1k':>8} {'ms':>6} {'p95 ms':>7}"
    )
    for c in result["cases"]:
        print(
            f"{c['robot']:<11} {c['condition']:<10} {c['rms_px']:>7} {c['p95_px']:>7} "
            f"{c['band_rms_px']:>8} {c['band_p95_px']:>8} {c['losses_per_1000']:>8} "
            f"{c['ms_mean']:>6} {c['ms_p95']:>7}"
        )


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi bench track``."""
    cfg = parse(TrackBenchConfig, argv, "ddpmi bench track", __doc__)
    bad = [c for c in cfg.conditions if c not in CONDITIONS]
    if bad:
        print(
            f"ddpmi bench track: unknown condition(s) {bad}; one of {CONDITIONS}", file=sys.stderr
        )
        return 2
    if cfg.frames < 1 or cfg.noise_grey < 0 or cfg.blur_px < 1:
        print(
            "ddpmi bench track: need --frames >= 1, --noise-grey >= 0, --blur-px >= 1",
            file=sys.stderr,
        )
        return 2
    cases = []
    for robot in cfg.robots:
        for condition in cfg.conditions:
            print(f"track: {robot} {condition} ...", file=sys.stderr)
            cases.append(run_case(robot, condition, cfg))
    result = {"machine": _machine(), "frames": cfg.frames, "cases": cases}
    return finish(result, cfg.json, _table)
