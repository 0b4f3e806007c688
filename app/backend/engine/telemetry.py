"""What the session engine publishes each control step, and its event records.

One :class:`StepRecord` per control step goes to every consumer (recorder, Rerun
logger, GUI, API stream). Records are immutable snapshots: consumers may keep them.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from app.interfaces.arm import ArmJointStates
from app.interfaces.camera import Frame


class EngineState(enum.StrEnum):
    """Session states, mirroring CRTK and the dVRK console."""

    DISABLED = "DISABLED"
    ENABLED = "ENABLED"
    HOMED = "HOMED"
    RUNNING = "RUNNING"
    PAUSED = "PAUSED"
    CONVERGED = "CONVERGED"
    FAULT = "FAULT"


class Phase(enum.StrEnum):
    """The paper's phases, labelled online by :mod:`app.control.phases`."""

    IDLE = "idle"
    LEARNING = "learning"
    CONVERGING = "converging"
    CONTACT = "contact"
    CONVERGED = "converged"


@dataclasses.dataclass(frozen=True)
class SessionEvent:
    """Something that happened: a goal, a mode change, an E-stop, a fault, a phase change."""

    step: int
    """Control step at which it happened."""
    t_s: float
    """Session time, s since the session started (monotonic)."""
    kind: str
    """Machine-readable kind, e.g. ``"target"``, ``"estop"``, ``"fault"``, ``"phase"``."""
    level: str
    """``"info"``, ``"warning"`` or ``"error"``."""
    message: str
    """Human-readable text."""
    data: dict = dataclasses.field(default_factory=dict)
    """Extra machine-readable fields (JSON-serialisable)."""


@dataclasses.dataclass(frozen=True)
class StepRecord:
    """Snapshot of one control step. Arrays are copies owned by the record."""

    step: int
    """Control step index, from 0 at session start."""
    t_s: float
    """Session time, s (monotonic; sim time in lockstep mode)."""
    wall_time_s: float
    """Unix time of the step, s."""
    state: EngineState
    """Engine state after the step."""
    phase: Phase
    """Phase label after the step."""
    mode: str
    """``"autonomy"``, ``"teleop"`` or ``"idle"``."""
    goal_kind: str
    """``"target"``, ``"curvature"``, ``"radius"``, ``"none"`` (later issues add more)."""
    theta: np.ndarray
    """Measured controlled inputs, ``(n,)``."""
    theta_ref: np.ndarray
    """Reference the command is built on (the arm's latest setpoint), ``(n,)``."""
    theta_cmd: np.ndarray
    """Absolute command sent this step, ``(n,)`` (``theta_ref + dtheta``; the setpoint when holding)."""
    dtheta: np.ndarray
    """Commanded increment this step, ``(n,)`` (zeros when holding)."""
    points: np.ndarray
    """Tracked feature points, ``(M, 2)`` px; NaN rows where invalid."""
    points_valid: np.ndarray
    """``(M,) bool``."""
    gamma: np.ndarray
    """Feedback feature vector Γ (filtered, as the controller used it), ``(N,)``."""
    gamma_d: np.ndarray
    """Goal Γd, ``(N,)``; NaN when no goal is set."""
    ede: float
    """Euclidean distance error ‖Γ − Γd‖ (px, or px of radius in shape mode); NaN without a goal."""
    ymm: float
    """Yoshikawa manipulability √det(Ĵ Ĵᵀ) of the current estimate."""
    jacobian: np.ndarray
    """Estimated combined Jacobian Ĵ, ``(N, n)``."""
    controller_status: str
    """The controller's status for this step (``"ok"``, ``"probing"``, ``"hold_invalid"`` ...)."""
    jacobian_updated: bool
    """True when the Broyden update was applied this step."""
    loop_hz: float
    """Measured control-loop rate, Hz (EMA)."""
    frame: Frame | None = None
    """The camera frame the features came from (None in ground-truth mode)."""
    true_points: np.ndarray | None = None
    """Simulation only: ground-truth feature pixels ``(M, 2)``."""
    contact_true: bool | None = None
    """Simulation only: the simulator's contact flag for the robot this step."""
    events: tuple[SessionEvent, ...] = ()
    """Events raised during this step."""
    arm_joints: ArmJointStates | None = None
    """Every joint as the arm publishes it (a PSM's ``N`` joints under the dVRK's names; an
    arm without other joints: its inputs); ``servo`` only when a command went out this step.
    None when unknown (no feedback yet, records rebuilt from a recording)."""
