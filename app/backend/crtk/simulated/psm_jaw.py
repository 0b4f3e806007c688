"""The PSM's jaw: a joint of its own (``/PSM1/jaw/*``), simulated without dynamics.

Its measured position is its setpoint. ``servo_jp`` sets it at once, ``move_jp`` follows a
trajectory at the tool joints' limits (the arm reports busy meanwhile), ``servo_jf`` holds the
position and reports the commanded effort. Angles are clipped to the tool's jaw limits.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from app.backend.crtk.simulated.trajectory import TOOL_A_MAX, TOOL_V_MAX, Trajectory

#: Jaw limits of the known tools (dVRK 2.4 tool files), rad; others use the 400117's.
JAW_LIMITS = {"LARGE_NEEDLE_DRIVER_400006": (-0.698132, 1.39626)}
DEFAULT_JAW_LIMITS = (-0.349066, 0.872665)


@dataclasses.dataclass(frozen=True)
class JointSample:
    """Positions, velocities and efforts of a set of joints at one instant."""

    position: np.ndarray
    """rad or m."""
    velocity: np.ndarray
    """rad/s or m/s."""
    effort: np.ndarray
    """N m or N (commanded; the simulation has no dynamics)."""


class Jaw:
    """One jaw joint.

    Args:
        tool: The instrument's name (picks the limits).
        period_s: Shortest move, s.
    """

    def __init__(self, tool: str = "", period_s: float = 0.01) -> None:
        self.limits = JAW_LIMITS.get(tool, DEFAULT_JAW_LIMITS)
        """(lower, upper), rad."""
        self.period_s = period_s
        self._q, self._v, self._effort = 0.0, 0.0, 0.0
        self._traj: Trajectory | None = None

    @property
    def busy(self) -> bool:
        """True while a ``move_jp`` runs."""
        return self._traj is not None

    def servo_jp(self, q: float) -> None:
        """Set the angle at once, rad."""
        self._traj, self._effort = None, 0.0
        self._q = float(np.clip(q, *self.limits))

    def move_jp(self, q: float, ratio: float, now: float) -> None:
        """Move to ``q`` rad along a trajectory starting at ``now``, s."""
        goal = float(np.clip(q, *self.limits))
        self._effort = 0.0
        self._traj = Trajectory(
            np.array([self._q]),
            np.array([goal]),
            np.array([TOOL_V_MAX * ratio]),
            np.array([TOOL_A_MAX * ratio]),
            now,
            self.period_s,
        )

    def servo_jf(self, effort: float) -> None:
        """Effort mode, N m: the angle holds, the effort is reported."""
        self._traj, self._effort = None, float(effort)

    def hold(self) -> None:
        """Stop a move or an effort."""
        self._traj, self._effort = None, 0.0

    def tick(self, now: float) -> JointSample:
        """Advance the move to ``now``, s, and sample the joint."""
        self._v = 0.0
        if self._traj is not None:
            q, v = self._traj.at(now)
            self._q, self._v = float(q[0]), float(v[0])
            if self._traj.done(now):
                self._traj, self._v = None, 0.0
        return JointSample(np.array([self._q]), np.array([self._v]), np.array([self._effort]))
