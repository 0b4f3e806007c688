"""Trajectory following in the session engine (a mixin of ``SessionEngine``).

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

This mixin comes before :class:`app.backend.engine.loop.ControlStep` in the engine's MRO and
wraps its ``_autonomy`` and ``_on_converged`` through ``super()``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.backend.goals.goal import Goal, goal_indices, position_goal
from app.backend.goals.paths import TargetPath, TrackingStats

#: Path phases; "none" when no path is set.
PATH_PHASES = ("none", "approach", "follow", "done")


class PathFollowing:
    """Path state and the two hooks into the control step (see the module docstring)."""

    path: TargetPath | None = None
    path_phase: str = "none"
    path_dynamic: bool = True
    path_t_s: float = 0.0
    tracking: TrackingStats | None = None
    tracking_measured: TrackingStats | None = None

    # ---------------------------------------------------------------- path state
    def _path_goal(self, position: np.ndarray) -> Goal:
        if self.path is not None and self.path.units == "mm":
            return position_goal(*map(float, position), eps=self._goal_eps_of_path())
        return Goal("target", tuple(float(x) for x in position), "tip")

    def _goal_eps_of_path(self) -> float | None:
        goal = self.goal
        return None if goal is None else goal.eps

    def _start_path(self, path: TargetPath, dynamic: bool) -> Goal:
        """Install ``path``: the approach goal is its start (the caller sets it)."""
        self.path, self.path_dynamic = path, bool(dynamic)
        self._restart_path()
        return self._path_goal(path.start)

    def _restart_path(self) -> None:
        """Back to the approach (e.g. on Start): clock and tracking errors from zero."""
        self.path_phase = "approach" if self.path is not None else "none"
        self.path_t_s = 0.0
        self.tracking = TrackingStats()
        self.tracking_measured = TrackingStats()

    def _clear_path(self) -> None:
        """Forget the path (another goal was set, or a new session)."""
        self.path, self.path_phase = None, "none"

    def path_dict(self) -> dict[str, Any] | None:
        """JSON-friendly path state for the snapshot and ``ddpmi run --json``."""
        if self.path is None:
            return None
        track = self.tracking.as_dict() if self.tracking is not None else None
        measured = self.tracking_measured.as_dict() if self.tracking_measured else None
        return {
            "phase": self.path_phase,
            "t_s": self.path_t_s,
            "duration_s": self.path.duration_s,
            "units": self.path.units,
            "dynamic": self.path_dynamic,
            "points": self.path.as_rows(),
            "tracking": track,
            "tracking_measured": measured,
        }

    # ---------------------------------------------------------------- hooks
    def _autonomy(self, js, sp, sample):
        if self.path is not None and self.path_phase == "follow" and self.controller is not None:
            self._path_tick(sample)
        return super()._autonomy(js, sp, sample)  # type: ignore[misc]

    def _on_converged(self, state: Any) -> None:
        if self.path is not None and self.path_phase == "approach":
            self.path_phase = "follow"
            self.path_t_s = 0.0
            self.emit("path", f"on the path's start (EDE {state.ede:.2f}): following"
                      f" {self.path.duration_s:g} s", dynamic=self.path_dynamic)  # fmt: skip
            return
        if self.path is not None and self.path_phase == "follow":
            return  # a moving goal is never reached for good
        super()._on_converged(state)  # type: ignore[misc]

    def _path_tick(self, sample) -> None:
        """Move the goal to Γd(t), account the tracking error, advance the path clock."""
        path = self.path
        assert path is not None
        smp = path.sample(self.path_t_s)
        self.goal = self._path_goal(smp.position)
        motion = getattr(self.controller, "set_goal_motion", None)
        if smp.done:
            self.path_phase = "done"
            if motion is not None:
                motion(self.goal.gamma_d_array, None)
            else:
                self.controller.set_goal(self.goal.gamma_d_array)
            self.emit("path", self._path_summary(), **(self.path_dict() or {}))
            return
        if motion is not None and self.path_dynamic:
            motion(self.goal.gamma_d_array, smp.velocity)
        elif motion is not None:
            motion(self.goal.gamma_d_array, None)
        else:
            self.controller.set_goal(self.goal.gamma_d_array)
        self._account(sample, smp.position)
        self.path_t_s += self.period_s

    def _account(self, sample, target: np.ndarray) -> None:
        tip = goal_indices(self.goal, self.parts.roles)[0]
        if sample is not None and self.tracking_measured is not None:
            self.tracking_measured.add(float(np.linalg.norm(sample.points[tip] - target)))
        truth = self._true_tip(tip)
        if truth is not None and self.tracking is not None:
            self.tracking.add(float(np.linalg.norm(truth - target)))

    def _true_tip(self, tip: int) -> np.ndarray | None:
        """The simulator's true tip in the goal's unit (px, or mm for a sensor), else None."""
        world = self.parts.world
        if world is None:
            return None
        sensor = getattr(self.parts.source, "sensor", None)
        if self.path is not None and self.path.units == "mm":
            return None if sensor is None else sensor.true_positions()[tip]
        return np.asarray(world.true_points()[tip], dtype=float)

    def _path_summary(self) -> str:
        t = self.tracking if self.tracking is not None and self.tracking.n else None
        t = t or self.tracking_measured
        unit = self.path.units if self.path is not None else "px"
        if t is None or not t.n:
            return "path done"
        return f"path done: tracking error RMS {t.rms:.2f} {unit}, max {t.max:.2f} {unit}"
