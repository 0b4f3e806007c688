"""A private copy of the world's physics for look-ahead: target sampling and the oracle.

It shares the (read-only) ``MjModel`` but owns its ``MjData`` and drive, so nothing it does
touches the live simulation (safe while the real-time physics thread runs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from sim.actuation import Drive
from sim.projection import pinhole

if TYPE_CHECKING:
    from sim.world import SimWorld


class Rollout:
    """Physics from a snapshot of ``world``, driven directly through the drive model."""

    def __init__(
        self, world: SimWorld, data: mujoco.MjData | None = None, motor: np.ndarray | None = None
    ):
        """Args:
        world: The source world (model, drive constants, camera).
        data: Snapshot to start from (copied); None = the world's current state.
        motor: Motor positions of that snapshot ``(n,)``.
        """
        self.world = world
        self.model = world.model
        if data is None:
            data, motor = world.copy_state()
        else:
            d = mujoco.MjData(self.model)
            mujoco.mj_copyData(d, self.model, data)
            data = d
        self.data = data
        self.drive = Drive(world.design, world.actuation, world.drive.rest)
        self.drive.motor = np.array(motor, dtype=float)

    def steps(
        self,
        n: int,
        goal: np.ndarray | Callable[[int], np.ndarray],
        every: int = 0,
        on_step: Callable[[], None] | None = None,
    ) -> None:
        """Step ``n`` times towards ``goal`` (fixed, or a function of the step index)."""
        m, d, drive = self.model, self.data, self.drive
        dt = m.opt.timestep
        for k in range(n):
            g = goal(k) if callable(goal) else goal
            drive.slew(g, dt)
            d.ctrl[:] = drive.ctrl()
            mujoco.mj_step(m, d)
            if on_step is not None and every and k % every == 0:
                on_step()

    def move(
        self,
        q: np.ndarray,
        speed_fraction: float = 0.5,
        min_s: float = 0.3,
        on_step: Callable[[], None] | None = None,
    ) -> None:
        """Linear setpoint ramp to ``q`` at ``speed_fraction`` of the slew limit."""
        q0 = self.drive.motor.copy()
        duration = max(float(np.max(np.abs(q - q0) / (speed_fraction * self.drive.rates))), min_s)
        n = int(round(duration / self.model.opt.timestep))
        self.steps(n, lambda k: q0 + (q - q0) * min((k + 1) / n, 1.0), every=5, on_step=on_step)

    def settle(self, duration_s: float, on_step: Callable[[], None] | None = None) -> None:
        """Hold the motors for ``duration_s`` seconds."""
        n = int(round(duration_s / self.model.opt.timestep))
        self.steps(n, self.drive.motor.copy(), every=5, on_step=on_step)

    def points(self) -> np.ndarray:
        """``(M, 2)`` true pixels of the markers in this rollout (as ``world.true_points``)."""
        return self.world.points_in(self.data)

    def depths(self) -> np.ndarray:
        """``(M,)`` depth of the markers in front of the camera, m."""
        w = self.world
        cam = pinhole(self.model, self.data, w.built.camera_id, *w.resolution)
        return cam.depth(w.marker_positions(self.data))
