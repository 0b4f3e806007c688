"""Goal commands in the session engine: each command's :class:`Goal`, its checks, and what a
new goal changes.

Tip targets, waypoints, a curvature; ``SetShape`` (S- or C-shape of two segments),
``SetMixed`` (tip and bend), ``SetSensorTarget`` (a 3-D sensor point) and ``SetPath`` (a
moving target, :mod:`app.backend.engine.path_following`). Goals in image pixels are refused
when the session's feedback is a 3-D sensor, and sensor goals when it is the camera.

ε follows the goal's unit (:meth:`GoalSetter.apply_eps`): a goal that carries its own ε
(S-shape 1/kpx, sensor mm) sets the session's ε while it is active; any other goal restores
the session's ε (px).

As for tip targets, a mixed goal converges only once the newest *raw* tip pixel agrees
within ε too (the low-pass lags a moving tip); the curvature rows are too noisy for that.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.context import EngineContext
from app.backend.engine.path_following import PathFollower
from app.backend.engine.telemetry import EngineState
from app.backend.goals.goal import (
    Goal,
    GoalError,
    curvature_goal,
    goal_indices,
    mixed_goal,
    position_goal,
    s_shape_goal,
    target_goal,
    waypoint_goals,
)
from app.backend.goals.paths import PathError, TargetPath
from app.interfaces.features import FeatureSample

#: Goal commands in image pixels (refused when the feedback is a 3-D sensor).
PIXEL_GOALS = (c.SetTarget, c.SetWaypoints, c.SetCurvature, c.SetShape, c.SetMixed)

#: Every command that sets a goal.
GOAL_COMMANDS = (*PIXEL_GOALS, c.SetSensorTarget, c.SetPath)


def path_from_rows(rows: tuple[tuple[float, ...], ...]) -> TargetPath:
    """A :class:`TargetPath` from ``((t_s, u, v), ...)`` px or ``((t_s, x, y, z), ...)`` mm.

    Raises:
        PathError: rows of mixed or wrong length, or an invalid path.
    """
    widths = {len(r) for r in rows}
    if len(widths) != 1 or next(iter(widths)) not in (3, 4):
        raise PathError("path points must all be (t_s, u, v) px or all (t_s, x, y, z) mm")
    units = "px" if len(rows[0]) == 3 else "mm"
    return TargetPath([r[0] for r in rows], [r[1:] for r in rows], units)


class GoalSetter:
    """Turns goal commands into the session's goal (see the module docstring)."""

    def __init__(self, ctx: EngineContext, path: PathFollower) -> None:
        self.ctx = ctx
        self.path = path
        self.session_eps: float | None = None
        """ε of px goals, set by the operator; a goal with its own unit keeps its ε."""
        self._last_sample: FeatureSample | None = None

    @property
    def point_dim(self) -> int:
        """2 for camera feedback (px), 3 for a 3-D sensor (mm)."""
        return int(getattr(self.ctx.parts.source, "point_dim", 2))

    # ---------------------------------------------------------------- checks and goals
    def check(self, cmd: c.Command) -> None:
        """State-free checks of a goal command against the image and the feedback's dimension.

        Raises:
            GoalError, PathError: with a message saying what is wrong.
        """
        dim = self.point_dim
        if dim == 3 and isinstance(cmd, PIXEL_GOALS):
            raise GoalError(
                "this session's feedback is a 3-D sensor (mm): set a SetSensorTarget or a mm path"
            )
        if dim == 2 and isinstance(cmd, c.SetSensorTarget):
            raise GoalError("SetSensorTarget needs 3-D sensor feedback (--feedback em|fbg)")
        if isinstance(cmd, c.SetPath):
            self.check_path(cmd)
        elif isinstance(cmd, GOAL_COMMANDS):
            goals = self.goals_of(cmd)
            if isinstance(cmd, c.SetShape | c.SetMixed):
                goal_indices(goals[0], self.ctx.parts.roles)

    def check_path(self, cmd: c.SetPath) -> TargetPath:
        """The path of ``cmd``, checked against the image or the sensor's range."""
        path = path_from_rows(cmd.points)
        if path.dim != self.point_dim:
            want = "(t_s, u, v) px" if self.point_dim == 2 else "(t_s, x, y, z) mm"
            raise PathError(f"this session's feedback needs path points {want}")
        resolution = self.ctx.parts.resolution
        if path.units == "px" and (bad := path.outside(resolution)) is not None:
            (u, v), (w, h) = path.points[bad], resolution
            raise PathError(f"path point {bad} ({u:.1f}, {v:.1f}) px is outside the {w}x{h} image")
        if path.units == "mm":  # every point within the sensor's range
            for p in path.points:
                position_goal(*map(float, p))
        return path

    def goals_of(self, cmd: c.Command) -> list[Goal]:
        """The goal (and the waypoints after it) of a goal command other than ``SetPath``."""
        res = self.ctx.parts.resolution
        if isinstance(cmd, c.SetTarget):
            return [target_goal(cmd.u, cmd.v, res)]
        if isinstance(cmd, c.SetWaypoints):
            return waypoint_goals(cmd.points, res)
        if isinstance(cmd, c.SetCurvature):
            return [curvature_goal(radius_px=cmd.radius_px, kappa=cmd.kappa)]
        if isinstance(cmd, c.SetShape):
            return [s_shape_goal(cmd.radii, eps=cmd.eps)]
        if isinstance(cmd, c.SetMixed):
            return [
                mixed_goal(cmd.u, cmd.v, cmd.radius_px, res, curvature_weight=cmd.curvature_weight)
            ]
        if isinstance(cmd, c.SetSensorTarget):
            return [position_goal(cmd.x, cmd.y, cmd.z, eps=cmd.eps)]
        raise TypeError(f"{type(cmd).__name__} is not a goal command")

    # ---------------------------------------------------------------- setting a goal
    def set(self, goal: Goal, waypoints: list[Goal], source: str, *, path: bool = False) -> str:
        """Make ``goal`` the session's goal (``path``: it is a path's approach).

        Raises:
            GoalError: when the session has no markers for the goal's role.
        """
        ctx, s = self.ctx, self.ctx.session
        idx = goal_indices(goal, ctx.parts.roles)
        ctx.parts.roles.setdefault(goal.role, idx)  # e.g. "mixed" composed from tip + curvature
        if not path:
            self.path.clear()
        kind_changed = s.goal is None or goal.kind != s.goal.kind
        s.goal, s.waypoints = goal, waypoints
        self.apply_eps(goal)
        if s.controller is not None and not kind_changed:
            s.controller.set_goal(goal.gamma_d_array)
            self.apply_weights(goal)
        elif s.controller is not None:
            ctx.restart_estimate(goal)  # another feature (another N); keep running if we were
        if s.controller is not None and ctx.machine.state is EngineState.CONVERGED:
            ctx.machine.to(EngineState.RUNNING)
        more = f" (+{len(waypoints)} waypoints)" if waypoints else ""
        ctx.emit(
            "goal",
            f"goal: {goal.describe()}{more}",
            goal=goal.kind,
            gamma_d=list(goal.gamma_d),
            source=source,
            waypoints=[list(w.gamma_d) for w in waypoints],
        )
        return goal.describe()

    def set_path(self, cmd: c.SetPath) -> str:
        """Install the path of ``cmd``; its start is the approach goal."""
        path = self.check_path(cmd)
        how = "dynamic" if cmd.dynamic else "static"
        self.set(self.path.start(path, cmd.dynamic), [], cmd.source, path=True)
        msg = f"path of {path.duration_s:g} s ({len(path.times)} samples, {how}): approaching"
        self.ctx.emit("path", msg, points=path.as_rows(), dynamic=cmd.dynamic, source=cmd.source)
        return msg

    # ---------------------------------------------------------------- per-goal settings
    def apply_eps(self, goal: Goal) -> None:
        """ε follows the goal's unit: the goal's own ε, else the session's (px) ε."""
        ctx = self.ctx
        if self.session_eps is None:
            self.session_eps = ctx.controller_config.eps
        want = self.session_eps if goal.eps is None else goal.eps
        if want != ctx.controller_config.eps:
            ctx.controller_config = dataclasses.replace(ctx.controller_config, eps=want)
            if ctx.session.controller is not None:
                ctx.session.controller.set_config(ctx.controller_config)

    def apply_weights(self, goal: Goal) -> None:
        """Per-component weights of the goal on the current controller (when it takes them)."""
        set_weights = getattr(self.ctx.session.controller, "set_weights", None)
        if set_weights is not None:
            set_weights(None if goal.weights is None else np.asarray(goal.weights))

    # ---------------------------------------------------------------- convergence
    def note_sample(self, sample: FeatureSample | None) -> None:
        """Keep the newest sample for :meth:`raw_tip_agrees`."""
        if sample is not None:
            self._last_sample = sample

    def raw_tip_agrees(self) -> bool:
        """For a mixed or 3-D goal: the newest raw tip is within ε of the goal's."""
        goal, sample = self.ctx.session.goal, self._last_sample
        if goal is None or sample is None or goal.kind not in ("mixed", "position3d"):
            return True
        tip = goal_indices(goal, self.ctx.parts.roles)[0]
        err = np.linalg.norm(sample.points[tip] - goal.gamma_d_array[: goal.point_dim])
        return bool(err <= self.ctx.controller_config.eps)
