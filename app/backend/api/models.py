"""Typed request and response bodies of the API (what ``/openapi.json`` declares).

Requests forbid unknown fields; enum-like fields are ``Literal`` (the schema lists the
choices). Responses mirror :meth:`app.backend.engine.snapshot.EngineSnapshot.as_json` and the
controller parameters; :data:`ERRORS` names the error answers a route can give.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, FiniteFloat

from app.backend.engine.telemetry import EngineState, Phase
from app.control.config import J0Mode, QPBackend

Mode = Literal["teleop", "autonomy"]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TargetBody(_Body):
    """An image-plane target for the tip, px."""

    u: FiniteFloat
    v: FiniteFloat


class WaypointsBody(_Body):
    """Targets visited in order, px."""

    waypoints: list[tuple[FiniteFloat, FiniteFloat]] = Field(min_length=1, max_length=1000)


class CurvatureBody(_Body):
    """A shape goal: `radius_px` (1/κ, px) or `kappa` (1/px), exactly one."""

    radius_px: FiniteFloat | None = None
    kappa: FiniteFloat | None = None


class ShapeBody(_Body):
    """S-shape goal: signed radii (px) of the two segments; `eps` in 1/kpx."""

    radii: tuple[float, float]
    eps: FiniteFloat | None = Field(default=None, gt=0.0)


class MixedBody(_Body):
    """Tip target (px) and radius of curvature (px) at once."""

    u: FiniteFloat
    v: FiniteFloat
    radius_px: FiniteFloat
    curvature_weight: FiniteFloat | None = Field(default=None, gt=0.0)


class SensorTargetBody(_Body):
    """3-D tip goal in the sensor frame (`--feedback em|fbg` sessions), mm."""

    x: FiniteFloat
    y: FiniteFloat
    z: FiniteFloat
    eps: FiniteFloat | None = Field(default=None, gt=0.0)


class PathBody(_Body):
    """A moving target: rows `[t_s, u, v]` px (or `[t_s, x, y, z]` mm)."""

    points: list[list[FiniteFloat]] = Field(min_length=2, max_length=100_000)
    dynamic: bool = True


class SessionBody(_Body):
    """Choose robot, scene and seed (any may be omitted)."""

    robot: str | None = Field(default=None, max_length=64)
    scene: str | None = Field(default=None, max_length=512)
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1)
    tracker: Literal["markers", "lk"] | None = None


class PointsBody(_Body):
    """LK feature points on the image, px, base to tip (the last is the tip)."""

    points: list[tuple[FiniteFloat, FiniteFloat]] = Field(min_length=1, max_length=8)


class JogBody(_Body):
    """Teleop: move one controlled input by `delta` (rad or m)."""

    joint: int | str
    delta: FiniteFloat


class ModeBody(_Body):
    """`teleop` or `autonomy`."""

    mode: Mode


class ControlBody(_Body):
    """Ask for control; `force` takes it over."""

    force: bool = False


class NoGoBody(_Body):
    """No-go rectangles `(u_min, v_min, u_max, v_max)` px."""

    rects: list[tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]] = Field(max_length=32)


class EnableBody(_Body):
    """Enable (and home) the arm."""

    home: bool = True


class ParamsBody(_Body):
    """Controller parameters; omitted fields keep their value."""

    beta: FiniteFloat | None = Field(default=None, ge=0.0, le=1.0)
    j0_mode: J0Mode | None = None
    j0_scale: FiniteFloat | None = None
    step_max: list[FiniteFloat] | None = None
    eps_px: FiniteFloat | None = Field(default=None, ge=0.0)
    filter_lambda: FiniteFloat | None = Field(default=None, gt=0.0)
    qp_backend: QPBackend | None = None


class CommandResponse(BaseModel):
    """What the engine said."""

    ok: bool
    message: str


class ErrorResponse(BaseModel):
    """An error answer: why nothing changed."""

    detail: Any
    """A message (or, for 422 on a malformed body, the validation errors)."""


class ParamsModel(BaseModel):
    """The controller parameters in force."""

    beta: float
    j0_mode: J0Mode
    j0_scale: float
    step_max: list[float] | None
    eps_px: float
    filter_lambda: float
    qp_backend: QPBackend
    period_s: float
    stall_reprobe: bool
    gate_fraction: float


class GoalModel(BaseModel):
    """The active goal."""

    kind: str
    gamma_d: list[float | None]
    role: str
    eps: float | None
    weights: list[float] | None
    unit: str


class EventModel(BaseModel):
    """One session event."""

    step: int
    t_s: float | None
    kind: str
    level: str
    message: str


Vector = list[float | None]
"""Numbers with NaN/inf as null."""


class StateModel(BaseModel):
    """`GET /api/state` and every message of `/api/stream`. The step fields (from `t_s` on)
    are absent before the first step; arrays carry NaN/inf as null."""

    model_config = ConfigDict(extra="allow")

    state: EngineState
    mode: Mode
    phase: Phase
    estop: bool
    fault: str | None
    control_holder: str | None
    robot: str
    scene: str
    seed: int
    arm: Literal["sim", "crtk"] | str
    method: str
    joint_names: list[str]
    marker_names: list[str]
    resolution: list[int]
    goal: GoalModel | None
    target: Vector | None
    waypoints: list[Vector]
    nogo: list[list[float]]
    eps_px: float | None
    events: list[EventModel]
    feedback: str
    point_dim: int
    point_unit: str
    path: dict[str, Any] | None
    shape_fit: list[dict[str, Any]]
    step: int
    ede: float | None
    ymm: float | None
    jacobian: list[Vector] | None
    theta: Vector | None
    loop_hz: float | None
    t_s: float | None = None
    theta_cmd: Vector | None = None
    dtheta: Vector | None = None
    points: list[Vector] | None = None
    points_valid: list[bool] | None = None
    gamma: Vector | None = None
    gamma_d: Vector | None = None
    controller_status: str | None = None
    contact_true: bool | None = None


def _err(description: str) -> dict[str, Any]:
    return {"model": ErrorResponse, "description": description}


#: Error answers by status code (each route declares the ones it can give).
ERRORS: dict[int, dict[str, Any]] = {
    400: _err("a recording name outside the recordings folder"),
    401: _err("no or a wrong console token (consoles started with auth)"),
    403: _err("this source does not hold control, or a foreign Origin/Host"),
    404: _err("no such recording"),
    409: _err("the command is not allowed in the current state"),
    422: _err("a malformed body, or a value the engine refuses; nothing changed"),
    500: _err("the engine failed to execute the command"),
    504: _err("the engine did not answer in time (its loop is busy or stuck)"),
}


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The ``responses=`` of a route that can answer ``codes``."""
    return {code: ERRORS[code] for code in codes}


#: What every route can answer (the access checks run before any route).
ACCESS = (401, 403)
#: What a route that submits an engine command can answer.
COMMAND = (*ACCESS, 409, 422, 500, 504)
