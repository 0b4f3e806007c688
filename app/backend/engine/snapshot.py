"""One frozen read of the engine's state, for every operator view.

:class:`EngineSnapshot` is what the API (``GET /api/state``, the WebSocket stream) and the GUI
(status panel, overlay, tabs) read: built once per request or GUI tick by
``SessionEngine.snapshot()``, from what the engine published (no arm call), and never changed
afterwards. :meth:`EngineSnapshot.as_json` is the API's JSON object.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from app.backend.engine.path_following import path_json
from app.backend.engine.telemetry import EngineState, Phase, SessionEvent, StepRecord
from app.backend.goals.goal import Goal, GoalError, goal_indices
from app.backend.goals.paths import TargetPath
from app.backend.goals.shape_fit import fitted_arcs
from app.control.config import ControllerConfig
from app.interfaces.arm import JointLimits
from app.interfaces.features import FeatureSample


@dataclasses.dataclass(frozen=True)
class EngineSnapshot:
    """The engine's state at one instant (see the module docstring)."""

    state: EngineState
    """Session state."""
    mode: str
    """``autonomy`` or ``teleop``."""
    phase: Phase
    """Phase label of the latest step."""
    estop: bool
    """E-stop latched (needs Enable)."""
    fault: str
    """Why the engine is in FAULT, or ``""``."""
    holder: str | None
    """The command source holding control."""
    robot: str
    """Robot name."""
    scene: str
    """Scene name or path (or a hardware label)."""
    seed: int
    """Seed of the session."""
    arm_kind: str
    """``sim`` or ``crtk``."""
    method: str
    """Controller preset name."""
    joint_names: tuple[str, ...]
    """Names of the controlled inputs."""
    joint_limits: JointLimits
    """Their absolute limits (rad or m)."""
    marker_names: tuple[str, ...]
    """Names of the tracked points."""
    roles: dict[str, tuple[int, ...]]
    """Marker indices per role (a copy)."""
    resolution: tuple[int, int]
    """Image ``(width, height)``, px."""
    camera: str
    """Where frames come from (``sim``, ``ros:<topic>``, ``opencv:<spec>``, a 3-D sensor)."""
    tracker: str
    """``markers``, ``lk`` or ``none``."""
    pickable: bool
    """True when the operator can pick the feature points (the LK tracker)."""
    goal: Goal | None
    """The active goal."""
    waypoints: tuple[Goal, ...]
    """Goals still to visit after it."""
    nogo: tuple[tuple[float, float, float, float], ...]
    """No-go rectangles, px."""
    controller_config: ControllerConfig
    """The controller configuration in force."""
    feedback: str
    """Feature source: ``camera``, or a 3-D sensor (``em``, ``fbg``)."""
    point_dim: int
    """2 (px) or 3 (mm)."""
    point_unit: str
    """``px`` or ``mm``."""
    path: TargetPath | None
    """The path being followed, or None."""
    path_phase: str
    """``none``, ``approach``, ``follow`` or ``done``."""
    path_t_s: float
    """Path time, s."""
    path_dynamic: bool
    """Followed with velocity feed-forward."""
    tracking: dict[str, Any] | None
    """Tracking error of the simulator's true tip along the path (``n``, ``rms``, ``max``)."""
    tracking_measured: dict[str, Any] | None
    """Tracking error of the measured tip along the path."""
    world: Any
    """The simulator's world (ground truth for the 3-D view), None on hardware."""
    session_id: int
    """Changes when the session is rebuilt (``ChooseSession``)."""
    latest: StepRecord | None
    """The newest step record."""
    sample: FeatureSample | None
    """The newest feature sample (with its frame)."""
    events: tuple[SessionEvent, ...]
    """The newest events, oldest first."""

    @property
    def unit(self) -> str:
        """Unit of the EDE: the goal's, else the feedback's."""
        return self.point_unit if self.goal is None else self.goal.unit

    def path_json(self) -> dict[str, Any] | None:
        """The path state as the API shows it (None without a path)."""
        return path_json(
            self.path,
            self.path_phase,
            self.path_t_s,
            self.path_dynamic,
            self.tracking,
            self.tracking_measured,
        )

    def shape_fit(self) -> list[dict[str, Any]]:
        """Arcs fitted to the goal's points of the latest record (empty for other goals)."""
        rec, goal = self.latest, self.goal
        if rec is None or goal is None or goal.point_dim != 2 or np.shape(rec.points)[-1] != 2:
            return []
        try:
            idx = list(goal_indices(goal, self.roles))
        except GoalError:
            return []
        return fitted_arcs(goal.kind, np.asarray(rec.points, dtype=float)[idx])

    def as_json(self) -> dict[str, Any]:
        """The JSON object of ``GET /api/state`` (NaN and inf as null)."""
        goal = self.goal
        out: dict[str, Any] = {
            "state": self.state.value,
            "mode": self.mode,
            "phase": self.phase.value,
            "estop": self.estop,
            "fault": self.fault or None,
            "control_holder": self.holder,
            "robot": self.robot,
            "scene": self.scene,
            "seed": self.seed,
            "arm": self.arm_kind,
            "method": self.method,
            "joint_names": list(self.joint_names),
            "marker_names": list(self.marker_names),
            "resolution": list(self.resolution),
            "camera": self.camera,
            "tracker": self.tracker,
            "pickable": self.pickable,
            "goal": None if goal is None else goal_json(goal),
            "target": list(goal.gamma_d) if goal is not None and goal.kind == "target" else None,
            "waypoints": [list(w.gamma_d) for w in self.waypoints],
            "nogo": [list(r) for r in self.nogo],
            "eps_px": _num(self.controller_config.eps),
            "events": [event_dict(e) for e in self.events],
            "feedback": self.feedback,
            "point_dim": self.point_dim,
            "point_unit": self.point_unit,
            "path": self.path_json(),
            "shape_fit": [],
        }
        rec = self.latest
        if rec is None:
            out.update(step=0, ede=None, ymm=None, jacobian=None, theta=None, loop_hz=None)
            return out
        out.update(
            step=rec.step,
            t_s=_num(rec.t_s),
            ede=_num(rec.ede),
            ymm=_num(rec.ymm),
            jacobian=_arr(rec.jacobian),
            theta=_arr(rec.theta),
            theta_cmd=_arr(rec.theta_cmd),
            dtheta=_arr(rec.dtheta),
            points=_arr(rec.points),
            points_valid=[bool(v) for v in rec.points_valid],
            gamma=_arr(rec.gamma),
            gamma_d=_arr(rec.gamma_d),
            controller_status=rec.controller_status,
            loop_hz=_num(rec.loop_hz),
            contact_true=rec.contact_true,
            shape_fit=self.shape_fit(),
        )
        return out


def goal_json(goal: Goal) -> dict[str, Any]:
    """A goal as the API shows it."""
    return {
        "kind": goal.kind,
        "gamma_d": list(goal.gamma_d),
        "role": goal.role,
        "eps": goal.eps,
        "weights": None if goal.weights is None else list(goal.weights),
        "unit": goal.unit,
    }


def event_dict(ev: SessionEvent) -> dict[str, Any]:
    """One :class:`SessionEvent` as a dict."""
    return {
        "step": ev.step,
        "t_s": _num(ev.t_s),
        "kind": ev.kind,
        "level": ev.level,
        "message": ev.message,
    }


def _num(x: Any) -> float | None:
    """A float, or None for NaN/inf (JSON has neither)."""
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _arr(a: Any) -> Any:
    """Nested lists with NaN/inf as None."""
    if a is None:
        return None
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 0:
        return _num(arr)
    return [_arr(x) for x in arr]
