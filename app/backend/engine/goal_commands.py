"""The goals beyond the paper in the session engine (a mixin of ``SessionEngine``).

Commands ``SetShape`` (S-shape), ``SetMixed`` (tip and bend), ``SetSensorTarget`` (3-D
sensor point) and ``SetPath`` (a moving target, :mod:`app.backend.engine.path_following`): their
state-free checks (:meth:`BeyondGoals.prevalidate_beyond`, raising ``GoalError`` or
``PathError``, which the engine reports as invalid) and their handlers. Goals in image pixels
are refused when the session's feedback is a 3-D sensor, and sensor goals when it is the
camera.

ε follows the goal's unit (:meth:`BeyondGoals._apply_goal_eps`): a goal that carries its
own ε (S-shape 1/kpx, sensor mm) sets the session's ε while it is active; any other goal
restores the session's ε (px).

As for tip targets, a mixed goal converges only once the newest *raw* tip pixel agrees
within ε too (the low-pass lags a moving tip); the curvature rows are too noisy for that.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.path_following import PathFollowing
from app.backend.goals.goal import (
    Goal,
    GoalError,
    goal_indices,
    mixed_goal,
    position_goal,
    s_shape_goal,
)
from app.backend.goals.paths import PathError, TargetPath

#: Goal commands in image pixels (refused when the feedback is a 3-D sensor).
PIXEL_GOALS = (c.SetTarget, c.SetWaypoints, c.SetCurvature, c.SetShape, c.SetMixed)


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


class BeyondGoals(PathFollowing):
    """Checks and handlers of the S-shape, mixed, sensor and path commands."""

    @property
    def point_dim(self) -> int:
        """2 for camera feedback (px), 3 for a 3-D sensor (mm)."""
        return int(getattr(self.parts.source, "point_dim", 2))

    def prevalidate_beyond(self, cmd: c.Command) -> None:
        """State-free checks of the goal commands against the feedback's dimension.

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
        if isinstance(cmd, c.SetShape):
            goal_indices(s_shape_goal(cmd.radii, eps=cmd.eps), self.parts.roles)
        elif isinstance(cmd, c.SetMixed):
            goal = mixed_goal(cmd.u, cmd.v, cmd.radius_px, self.parts.resolution,
                              curvature_weight=cmd.curvature_weight)  # fmt: skip
            goal_indices(goal, self.parts.roles)
        elif isinstance(cmd, c.SetSensorTarget):
            position_goal(cmd.x, cmd.y, cmd.z, eps=cmd.eps)
        elif isinstance(cmd, c.SetPath):
            self._check_path(cmd)

    def _check_path(self, cmd: c.SetPath) -> TargetPath:
        path = path_from_rows(cmd.points)
        if path.dim != self.point_dim:
            want = "(t_s, u, v) px" if self.point_dim == 2 else "(t_s, x, y, z) mm"
            raise PathError(f"this session's feedback needs path points {want}")
        if path.units == "px" and (bad := path.outside(self.parts.resolution)) is not None:
            (u, v), (w, h) = path.points[bad], self.parts.resolution
            raise PathError(f"path point {bad} ({u:.1f}, {v:.1f}) px is outside the {w}x{h} image")
        if path.units == "mm":  # every point within the sensor's range
            for p in path.points:
                position_goal(*map(float, p))
        return path

    # ---------------------------------------------------------------- handlers
    def _on_SetShape(self, cmd: c.SetShape) -> str:
        return self._set_goal(s_shape_goal(cmd.radii, eps=cmd.eps), [], cmd.source)

    def _on_SetMixed(self, cmd: c.SetMixed) -> str:
        goal = mixed_goal(cmd.u, cmd.v, cmd.radius_px, self.parts.resolution,
                          curvature_weight=cmd.curvature_weight)  # fmt: skip
        return self._set_goal(goal, [], cmd.source)

    def _on_SetSensorTarget(self, cmd: c.SetSensorTarget) -> str:
        return self._set_goal(position_goal(cmd.x, cmd.y, cmd.z, eps=cmd.eps), [], cmd.source)

    def _on_SetPath(self, cmd: c.SetPath) -> str:
        path = self._check_path(cmd)
        how = "dynamic" if cmd.dynamic else "static"
        self._set_goal(self._start_path(path, cmd.dynamic), [], cmd.source, path=path)
        msg = f"path of {path.duration_s:g} s ({len(path.times)} samples, {how}): approaching"
        self.emit("path", msg, points=path.as_rows(), dynamic=cmd.dynamic, source=cmd.source)
        return msg

    # ---------------------------------------------------------------- convergence
    def _autonomy(self, js, sp, sample):
        if sample is not None:
            self._goal_sample = sample
        return super()._autonomy(js, sp, sample)  # type: ignore[misc]

    def _on_converged(self, state) -> None:
        if not self._raw_tip_agrees():
            return  # the filtered features agree, the newest raw tip not yet: keep settling
        super()._on_converged(state)  # type: ignore[misc]

    def _raw_tip_agrees(self) -> bool:
        goal, sample = self.goal, getattr(self, "_goal_sample", None)
        if goal is None or sample is None or goal.kind not in ("mixed", "position3d"):
            return True
        tip = goal_indices(goal, self.parts.roles)[0]
        err = np.linalg.norm(sample.points[tip] - goal.gamma_d_array[: goal.point_dim])
        return bool(err <= self.controller_config.eps)

    # ---------------------------------------------------------------- per-goal settings
    def _apply_goal_eps(self, goal: Goal) -> None:
        """ε follows the goal's unit: the goal's own ε, else the session's (px) ε."""
        base = getattr(self, "_session_eps", None)
        if base is None:
            base = self._session_eps = self.controller_config.eps
        want = base if goal.eps is None else goal.eps
        if want != self.controller_config.eps:
            self.controller_config = dataclasses.replace(self.controller_config, eps=want)
            if self.controller is not None:
                self.controller.set_config(self.controller_config)

    def _apply_goal_weights(self, goal: Goal) -> None:
        """Per-component weights of the goal on the current controller (when it takes them)."""
        set_weights = getattr(self.controller, "set_weights", None)
        if set_weights is not None:
            set_weights(None if goal.weights is None else np.asarray(goal.weights))
