"""Trajectory following in the session engine.

A path (:class:`app.backend.goals.paths.TargetPath`, command ``SetPath``) runs in three phases:

1. ``approach``: the goal is the path's start, a fixed target; the controller learns Ĵ and
   converges there as for any target;
2. ``follow``: on that convergence the path clock starts; every control step the goal moves
   to Γd(t) (t advances one control period per autonomy step, so pauses do not skip
   ahead), with its velocity Γ̇d(t) for the dynamic controller
   (:class:`app.control.dynamic.DynamicDDPMIController`) or as a plain new goal for the
   static loop; the engine never enters CONVERGED on the way; the tracking error
   ‖tip(t) − Γd(t)‖ is accumulated (true tip in simulation, and the measured one);
3. ``done``: after the last sample the goal stays at the path's end and the session
   converges there as usual.

The control step (:class:`app.backend.engine.loop.ControlStep`) calls :meth:`PathFollower.tick`
before each autonomy step and offers it every convergence (:meth:`PathFollower.on_converged`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.backend.engine.context import EngineContext
from app.backend.goals.goal import Goal, goal_indices, position_goal
from app.backend.goals.paths import TargetPath, TrackingStats
from app.interfaces.features import FeatureSample

#: Path phases; "none" when no path is set.
PATH_PHASES = ("none", "approach", "follow", "done")


def _stats(t: TrackingStats | None) -> dict[str, Any] | None:
    return t.as_dict() if t is not None else None


def path_json(
    path: TargetPath | None,
    phase: str,
    t_s: float,
    dynamic: bool,
    tracking: dict[str, Any] | None,
    tracking_measured: dict[str, Any] | None,
) -> dict[str, Any] | None:
    """The path state as JSON (None without a path)."""
    if path is None:
        return None
    return {
        "phase": phase,
        "t_s": t_s,
        "duration_s": path.duration_s,
        "units": path.units,
        "dynamic": dynamic,
        "points": path.as_rows(),
        "tracking": tracking,
        "tracking_measured": tracking_measured,
    }


class PathFollower:
    """Path state and the two hooks into the control step (see the module docstring)."""

    def __init__(self, ctx: EngineContext) -> None:
        self.ctx = ctx
        self.path: TargetPath | None = None
        """The path being followed (None: none set)."""
        self.phase: str = "none"
        """One of :data:`PATH_PHASES`."""
        self.dynamic: bool = True
        """Follow with the velocity feed-forward (the dynamic controller)."""
        self.t_s: float = 0.0
        """Path time, s (advances one control period per autonomy step while following)."""
        self.tracking: TrackingStats | None = None
        """Error of the simulator's true tip from Γd(t) (None on hardware)."""
        self.tracking_measured: TrackingStats | None = None
        """Error of the measured tip from Γd(t)."""

    # ---------------------------------------------------------------- path state
    def goal_at(self, position: np.ndarray) -> Goal:
        """The fixed goal at one point of the path (px tip target, or a mm sensor point)."""
        if self.path is not None and self.path.units == "mm":
            goal = self.ctx.session.goal
            return position_goal(*map(float, position), eps=None if goal is None else goal.eps)
        return Goal("target", tuple(float(x) for x in position), "tip")

    def start(self, path: TargetPath, dynamic: bool) -> Goal:
        """Install ``path``: the approach goal is its start (the caller sets it)."""
        self.path, self.dynamic = path, bool(dynamic)
        self.restart()
        return self.goal_at(path.start)

    def restart(self) -> None:
        """Back to the approach (e.g. on Start): clock and tracking errors from zero."""
        self.phase = "approach" if self.path is not None else "none"
        self.t_s = 0.0
        self.tracking = TrackingStats()
        self.tracking_measured = TrackingStats()

    def clear(self) -> None:
        """Forget the path (another goal was set, or a new session)."""
        self.path, self.phase = None, "none"

    def as_dict(self) -> dict[str, Any] | None:
        """JSON-friendly path state for the snapshot and ``ddpmi run --json``."""
        return path_json(
            self.path,
            self.phase,
            self.t_s,
            self.dynamic,
            _stats(self.tracking),
            _stats(self.tracking_measured),
        )

    # ---------------------------------------------------------------- hooks
    def tick(self, sample: FeatureSample | None) -> None:
        """Before an autonomy step: move the goal along the path while following."""
        if (
            self.path is not None
            and self.phase == "follow"
            and self.ctx.session.controller is not None
        ):
            self._advance(sample)

    def on_converged(self, ede: float) -> bool:
        """A convergence: True when the path took it (start reached, or on the way)."""
        if self.path is not None and self.phase == "approach":
            self.phase = "follow"
            self.t_s = 0.0
            self.ctx.emit(
                "path",
                f"on the path's start (EDE {ede:.2f}): following {self.path.duration_s:g} s",
                dynamic=self.dynamic,
            )
            return True
        return self.path is not None and self.phase == "follow"  # a moving goal is never reached

    def _advance(self, sample: FeatureSample | None) -> None:
        """Move the goal to Γd(t), account the tracking error, advance the path clock."""
        path, s = self.path, self.ctx.session
        assert path is not None
        smp = path.sample(self.t_s)
        s.goal = goal = self.goal_at(smp.position)
        motion = getattr(s.controller, "set_goal_motion", None)
        if smp.done:
            self.phase = "done"
            if motion is not None:
                motion(goal.gamma_d_array, None)
            else:
                s.controller.set_goal(goal.gamma_d_array)
            self.ctx.emit("path", self._summary(), **(self.as_dict() or {}))
            return
        if motion is not None and self.dynamic:
            motion(goal.gamma_d_array, smp.velocity)
        elif motion is not None:
            motion(goal.gamma_d_array, None)
        else:
            s.controller.set_goal(goal.gamma_d_array)
        self._account(sample, smp.position)
        self.t_s += self.ctx.period_s

    def _account(self, sample: FeatureSample | None, target: np.ndarray) -> None:
        goal = self.ctx.session.goal
        assert goal is not None
        tip = goal_indices(goal, self.ctx.parts.roles)[0]
        if sample is not None and self.tracking_measured is not None:
            self.tracking_measured.add(float(np.linalg.norm(sample.points[tip] - target)))
        truth = self._true_tip(tip)
        if truth is not None and self.tracking is not None:
            self.tracking.add(float(np.linalg.norm(truth - target)))

    def _true_tip(self, tip: int) -> np.ndarray | None:
        """The simulator's true tip in the goal's unit (px, or mm for a sensor), else None."""
        parts = self.ctx.parts
        if parts.world is None:
            return None
        sensor = getattr(parts.source, "sensor", None)
        if self.path is not None and self.path.units == "mm":
            return None if sensor is None else sensor.true_positions()[tip]
        return np.asarray(parts.world.true_points()[tip], dtype=float)

    def _summary(self) -> str:
        t = self.tracking if self.tracking is not None and self.tracking.n else None
        t = t or self.tracking_measured
        unit = self.path.units if self.path is not None else "px"
        if t is None or not t.n:
            return "path done"
        return f"path done: tracking error RMS {t.rms:.2f} {unit}, max {t.max:.2f} {unit}"
