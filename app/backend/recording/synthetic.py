"""Synthetic sessions for tests and benchmarks: plausible steps with camera frames.

The frames look like a simulated endoscope view (smooth textured tissue, a bending tube
with coloured markers), so JPEG and H.264 sizes resemble rendered ones.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import cv2
import numpy as np

from app.backend.engine.telemetry import EngineState, Phase, SessionEvent, StepRecord
from app.backend.recording.meta import SessionMeta
from app.interfaces.arm import ArmJointStates, JointState
from app.interfaces.camera import Frame

#: The arm's own joints in synthetic sessions: a 5 mm snake PSM's, as the dVRK names them.
PSM_JOINT_NAMES = (
    "yaw",
    "pitch",
    "insertion",
    "roll",
    "wrist_pitch1",
    "wrist_yaw1",
    "wrist_yaw2",
    "wrist_pitch2",
)


def _psm(theta: np.ndarray) -> np.ndarray:
    """Inputs (bend_x, bend_y, insert) -> the PSM's joints (paired wrist joints equal)."""
    bx, by, ins = theta
    return np.array([0.01, -0.02, ins, 0.3, bx, by, by, bx], dtype=float)


def _psm_joints(
    theta: np.ndarray, ref: np.ndarray, cmd: np.ndarray, wall: float, t: float
) -> ArmJointStates:
    names, now = PSM_JOINT_NAMES, time.monotonic()
    vel = np.linspace(-0.1, 0.1, len(names))
    return ArmJointStates(
        JointState(names, _psm(theta), t, now, vel, np.zeros(len(names))),
        JointState(names, _psm(ref), t, now),
        JointState(names, _psm(cmd), wall, now),
    )


_PHASES = (Phase.LEARNING, Phase.CONVERGING, Phase.CONTACT, Phase.CONVERGED)


def synthetic_meta(*, goal_kind: str = "target", seed: int = 7, **kw: object) -> SessionMeta:
    """Meta of a 3-input, 3-marker session."""
    args: dict = dict(
        robot="synthetic",
        scene="free",
        seed=seed,
        method="ddpmi",
        config={
            "controller": {"beta": 0.7, "eps_px": 1.0, "step_max": [0.08, 0.08, 0.4]},
            "goal_kind": goal_kind,
        },
        joint_names=("bend_x", "bend_y", "insert"),
        marker_names=("base", "mid", "tip"),
        scene_text="[scene]\nname = 'free'\n",
    )
    args.update(kw)
    return SessionMeta(**args)  # type: ignore[arg-type]


class FrameMaker:
    """Renders ``(H, W, 3)`` frames of a tube bent by ``bend`` (rad)."""

    def __init__(self, width: int = 320, height: int = 240, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        tex = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 6)
        tex = (tex - tex.min()) / (np.ptp(tex) + 1e-9)
        self.bg = np.stack([150 + 60 * tex, 80 + 40 * tex, 70 + 30 * tex], -1).astype(np.uint8)
        self.w, self.h = width, height

    def __call__(self, bend: float) -> tuple[np.ndarray, np.ndarray]:
        """The frame and the three marker pixels ``(3, 2)``."""
        img = self.bg.copy()
        x, y = self.w / 2, self.h - 10.0
        pts = []
        for s in range(8):
            nx = x + 0.09 * self.h * np.sin(bend * s / 4)
            ny = y - 0.09 * self.h * np.cos(bend * s / 4)
            cv2.line(img, (int(x), int(y)), (int(nx), int(ny)), (200, 200, 210), 9)
            x, y = nx, ny
            pts.append((x, y))
        markers = np.array([pts[1], pts[4], pts[7]])
        for (u, v), c in zip(markers, [(255, 0, 0), (0, 255, 0), (0, 0, 255)], strict=True):
            cv2.circle(img, (int(u), int(v)), 4, c, -1)
        return img, markers


def synthetic_steps(
    n_steps: int,
    *,
    seed: int = 0,
    goal_kind: str = "target",
    width: int = 320,
    height: int = 240,
    frames: bool = True,
    dt_s: float = 0.04,
    t0_wall: float | None = None,
) -> Iterator[StepRecord]:
    """``n_steps`` records with random but reproducible content (events at a few steps)."""
    rng = np.random.default_rng(seed)
    make = FrameMaker(width, height, seed)
    wall0 = time.time() if t0_wall is None else t0_wall
    theta = np.zeros(3)
    jac = rng.normal(0, 10, (2 if goal_kind == "target" else 1, 3))
    for k in range(n_steps):
        dtheta = rng.uniform(-0.08, 0.08, 3)
        theta_ref = theta.copy()
        theta = theta + dtheta
        img, pts = make(0.8 * np.sin(k / 40.0))
        valid = rng.random(3) > 0.05
        pts_rec = np.where(valid[:, None], pts + rng.normal(0, 0.3, (3, 2)), np.nan)
        if goal_kind == "target":
            gamma, gamma_d = pts[2].copy(), np.array([200.0, 80.0])
        else:
            gamma, gamma_d = np.array([1 / 250 + 1e-4 * np.sin(k / 9)]), np.array([1 / 300])
        jac = jac + rng.normal(0, 0.1, jac.shape)
        events: tuple[SessionEvent, ...] = ()
        if k == 0:
            events = (
                SessionEvent(
                    0,
                    0.0,
                    "goal",
                    "info",
                    "goal set",
                    {"kind": goal_kind, "gamma_d": gamma_d.tolist()},
                ),
            )
        elif k == n_steps // 2:
            events = (
                SessionEvent(
                    k, k * dt_s, "params", "info", "beta changed", {"beta": 0.8 + 1e-17 * k}
                ),
            )
        yield StepRecord(
            step=k,
            t_s=k * dt_s,
            wall_time_s=wall0 + k * dt_s,
            state=EngineState.RUNNING,
            phase=_PHASES[min(3, 4 * k // max(1, n_steps))],
            mode="autonomy",
            goal_kind=goal_kind,
            theta=theta.copy(),
            theta_ref=theta_ref,
            theta_cmd=theta.copy(),
            dtheta=dtheta,
            points=pts_rec,
            points_valid=valid,
            gamma=gamma,
            gamma_d=gamma_d,
            ede=float(np.linalg.norm(gamma - gamma_d)),
            ymm=float(np.sqrt(abs(np.linalg.det(jac @ jac.T)))),
            jacobian=jac.copy(),
            controller_status="ok",
            jacobian_updated=bool(k % 2),
            loop_hz=25.0,
            frame=Frame(img, stamp_s=k * dt_s, index=k) if frames else None,
            true_points=pts,
            contact_true=bool(k % 50 > 40),
            events=events,
            arm_joints=_psm_joints(theta, theta_ref, theta, wall0 + k * dt_s, k * dt_s),
        )
