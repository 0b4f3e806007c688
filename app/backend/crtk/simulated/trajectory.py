"""Joint trajectories of ``move_jp``: synchronised trapezoidal velocity profiles.

The dVRK generates ``move_jp`` / ``move_cp`` trajectories with Reflexxes under per-joint velocity
and acceleration limits (``v_max``, ``a_max``) scaled by ``trajectory_j/set_ratio``. Here every
joint follows one normalised trapezoid ``s(t)`` from 0 to 1 (so all joints arrive together, along
a straight line in joint space), with the peak speed and acceleration of ``s`` the largest that
keep every joint within its limits. Trajectories start and end at rest.
"""

from __future__ import annotations

import math

import numpy as np

#: dVRK 2.4 PSM limits (``mtsIntuitiveResearchKitPSM.cpp``): yaw and pitch 90 deg/s and
#: 90 deg/s^2, insertion 0.2 m/s and 0.2 m/s^2, roll and wrist 1080 deg/s and 720 deg/s^2.
PSM_V_MAX = (math.radians(90.0), math.radians(90.0), 0.2)
PSM_A_MAX = (math.radians(90.0), math.radians(90.0), 0.2)
TOOL_V_MAX = math.radians(3 * 360.0)
TOOL_A_MAX = math.radians(2 * 360.0)


def psm_limits(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(v_max, a_max)`` of a PSM with ``n`` joints (rad/s or m/s, rad/s^2 or m/s^2)."""
    v = np.array(PSM_V_MAX + (TOOL_V_MAX,) * (n - 3))
    a = np.array(PSM_A_MAX + (TOOL_A_MAX,) * (n - 3))
    return v[:n], a[:n]


class Trajectory:
    """A rest-to-rest move from ``start`` to ``goal`` ``(N,)`` beginning at time ``t0``, s.

    Args:
        start: Positions at ``t0``, rad or m.
        goal: Positions at the end, rad or m.
        v_max: Per-joint speed limits ``(N,)`` (already scaled by the ratio).
        a_max: Per-joint acceleration limits ``(N,)``.
        t0: Start time, s (any monotonic clock).
        min_duration_s: Shortest duration (a move to the current position still lasts this).
    """

    def __init__(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        v_max: np.ndarray,
        a_max: np.ndarray,
        t0: float,
        min_duration_s: float = 0.0,
    ) -> None:
        self.start, self.goal, self.t0 = np.asarray(start, float), np.asarray(goal, float), t0
        dist = np.abs(self.goal - self.start)
        moving = dist > 1e-12
        if not np.any(moving):
            self._v = self._a = 1.0
            self._t_acc, self._t_flat = 0.0, 0.0
            self.duration = min_duration_s
            return
        v = float(np.min(v_max[moving] / dist[moving]))  # peak of ds/dt, 1/s
        a = float(np.min(a_max[moving] / dist[moving]))  # peak of d2s/dt2, 1/s^2
        if v * v / a > 1.0:  # no cruise phase: triangle
            v = math.sqrt(a)
        self._v, self._a = v, a
        self._t_acc = v / a
        self._t_flat = 1.0 / v - v / a
        self.duration = max(min_duration_s, 2 * self._t_acc + self._t_flat)
        self._scale = 2 * self._t_acc + self._t_flat  # time of the profile itself

    def _s(self, t: float) -> tuple[float, float]:
        """Normalised position and speed at ``t`` s after the start."""
        if self.duration <= 0 or not hasattr(self, "_scale"):
            return (1.0 if t >= self.duration else 0.0), 0.0
        ta, tf, v, a = self._t_acc, self._t_flat, self._v, self._a
        t = min(max(t, 0.0), self._scale)
        if t < ta:
            return 0.5 * a * t * t, a * t
        if t < ta + tf:
            return 0.5 * a * ta * ta + v * (t - ta), v
        td = self._scale - t
        return 1.0 - 0.5 * a * td * td, a * td

    def at(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities ``(N,)`` at time ``now``, s."""
        s, ds = self._s(now - self.t0)
        delta = self.goal - self.start
        return self.start + s * delta, ds * delta

    def done(self, now: float) -> bool:
        """True once the trajectory's duration has elapsed."""
        return now - self.t0 >= self.duration
