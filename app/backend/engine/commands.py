"""Commands to the session engine: frozen dataclasses on one thread-safe queue.

Every command source (GUI, API, CLI, tests) builds these and calls
``SessionEngine.submit(cmd)``; nothing outside the engine touches the arm.
Each command names its ``source`` (a client id such as ``"gui:3f2a"`` or ``"api"``):
only the source that holds control may move the robot (see :class:`AcquireControl`);
E-stop is accepted from any source.
"""

from __future__ import annotations

import dataclasses
from typing import Literal


@dataclasses.dataclass(frozen=True, kw_only=True)
class Command:
    """Base class of every command."""

    source: str = "local"
    """Who sent it: ``"gui:<client id>"``, ``"api"``, ``"cli"``, ``"test"`` ..."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetTarget(Command):
    """Overlay goal: drive the tip feature to pixel ``(u, v)``."""

    u: float
    """Image column, px (0 = left edge)."""
    v: float
    """Image row, px (0 = top edge)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetWaypoints(Command):
    """A sequence of overlay targets, visited in order (each until EDE <= ε)."""

    points: tuple[tuple[float, float], ...]
    """``((u, v), ...)`` px."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetCurvature(Command):
    """Shape goal on three body points: a radius of curvature (px) or a curvature κ (1/px)."""

    radius_px: float | None = None
    """Desired radius 1/κd, px (the paper uses 300 px). Exactly one of the two is set."""
    kappa: float | None = None
    """Desired curvature κd, 1/px."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Start(Command):
    """Start (or restart) autonomous control towards the current goal."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pause(Command):
    """Hold position, keep the learned Ĵ; ``Resume`` continues."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Resume(Command):
    """Continue after ``Pause``."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Stop(Command):
    """End autonomous control and hold; the goal is kept, Ĵ is reset on the next Start."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class EStop(Command):
    """Emergency stop: hold position at once; motion needs an explicit Enable afterwards."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Enable(Command):
    """Enable the arm (clears an E-stop or a FAULT), then home it when ``home`` is True."""

    home: bool = True
    """Also home the arm after enabling."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Home(Command):
    """Home the arm (requires ENABLED)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Disable(Command):
    """Disable the arm."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Jog(Command):
    """Teleop: move one controlled input by ``delta`` (switches to teleop mode)."""

    joint: int | str
    """Index into the arm's controlled inputs, or the joint's name."""
    delta: float
    """Increment in the joint's unit (rad or m); clipped to the step bounds."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetMode(Command):
    """Switch between teleop and autonomy with a smooth hand-over (no jump in command)."""

    mode: Literal["teleop", "autonomy"]
    """Target mode."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetParams(Command):
    """Change controller parameters; fields left as None keep their value."""

    beta: float | None = None
    """Broyden rate β in [0, 1]."""
    j0_mode: str | None = None
    """``"ones"``, ``"identity"``, ``"probe"`` ..."""
    j0_scale: float | None = None
    """Scale of the initial Jacobian (x1, x10, x100 ...)."""
    step_max: tuple[float, ...] | None = None
    """Per-joint |Δθ| bound per step; Δθmin = −Δθmax."""
    eps_px: float | None = None
    """Convergence threshold ε, px."""
    filter_lambda: float | None = None
    """Low-pass filter rate Λ, 1/s (joints and features)."""
    qp_backend: str | None = None
    """``"daqp"`` or ``"piqp"``."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetNoGo(Command):
    """Replace the operator's no-go regions (image rectangles the tip must stay out of)."""

    rects: tuple[tuple[float, float, float, float], ...]
    """``((u_min, v_min, u_max, v_max), ...)`` px; empty clears them."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ChooseSession(Command):
    """Rebuild the session on another robot / scene / seed (only when not RUNNING)."""

    robot: str | None = None
    """``"endowrist5"`` or ``"cm3"``; None keeps the current one."""
    scene: str | None = None
    """Built-in scene name or path to a scene file; None keeps the current one."""
    seed: int | None = None
    """Random seed (camera perturbation, noise, targets)."""
    tracker: Literal["markers", "lk"] | None = None
    """``markers`` or ``lk`` (on the simulator: the banded or the bare-metal instrument);
    None: the session's default."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class AcquireControl(Command):
    """Ask for control; granted when nobody holds it or when ``force`` hands it over."""

    force: bool = False
    """Take control from the current holder (an explicit hand-over)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ReleaseControl(Command):
    """Give control up."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SourceGone(Command):
    """The source went away (a browser closed): control is freed at once if it held it."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetShape(Command):
    """S-shape goal on five body points: signed radii of the two consecutive segments."""

    radii: tuple[float, float]
    """``(R1, R2)`` px, base segment first; same signs: a C, opposite signs: an S (positive
    when the segment turns clockwise on screen); |R| >= 5 px, ``inf``: a straight segment."""
    eps: float | None = None
    """Convergence threshold on ‖κ − κd‖, 1/kpx; None: the default (goals.S_SHAPE_EPS)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetMixed(Command):
    """Mixed goal "tip here, with this bend": a tip pixel and a radius of curvature at once."""

    u: float
    """Tip target column, px."""
    v: float
    """Tip target row, px."""
    radius_px: float
    """Radius of curvature of the curvature points, px."""
    curvature_weight: float | None = None
    """w, px of tip error per 1/kpx of curvature error in the weighted step and EDE;
    None: the default (goals.MIXED_CURVATURE_WEIGHT, 2)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetSensorTarget(Command):
    """3-D goal for a sensor session (``--feedback em|fbg``): the tip point in the sensor frame."""

    x: float
    """mm, sensor frame."""
    y: float
    """mm, sensor frame."""
    z: float
    """mm, sensor frame."""
    eps: float | None = None
    """Convergence threshold, mm; None: the default (goals.SENSOR_EPS_MM)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SetPath(Command):
    """A moving tip target: approach the path's start, then follow it in time."""

    points: tuple[tuple[float, ...], ...]
    """``((t_s, u, v), ...)`` px (or ``(t_s, x, y, z)`` mm in a sensor session); t_s from
    the start of the path, strictly increasing (see :mod:`app.backend.goals.paths`)."""
    dynamic: bool = True
    """Follow with the dynamic Broyden variant (feed-forward of the path's velocity,
    :mod:`app.control.dynamic`); False: the static loop with the goal moved each step."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PickPoints(Command):
    """The operator's feature points on the image, base to tip, for the LK tracker.

    The last point is the tip (a target goal), the first three feed curvature. A pick while
    running holds the arm and stops autonomy (Ĵ is estimated afresh on the next Start); the
    goal is kept when the new points still provide its role.
    """

    points: tuple[tuple[float, float], ...]
    """``((u, v), ...)`` px on the current image, 1 to 8 of them."""
