"""Joint moves of the simulated arm: the cosine trajectory and the ``move_jp`` handle."""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from sim.arm import SimArm


class Plant(Protocol):
    """What the arm needs from the world: its clock, lock, motors and a way to let time pass."""

    lock: threading.RLock
    realtime: bool

    @property
    def time_s(self) -> float:
        """Simulation time, s."""
        ...

    def motor_position(self) -> np.ndarray:
        """Motor positions in input units ``(n,)``."""
        ...

    def run(self, duration_s: float) -> None:
        """Lockstep: step physics for ``duration_s``; real time: wait until that much sim time passed."""
        ...


class JointMove:
    """A cosine-profile joint trajectory from ``q0`` to ``q1`` starting at ``t0``."""

    def __init__(self, q0: np.ndarray, q1: np.ndarray, t0: float, duration: float):
        self.q0, self.q1, self.t0, self.duration = q0, q1, t0, duration
        self.active = True
        self.reached = False
        self.done = threading.Event()

    def point(self, t: float) -> np.ndarray:
        tau = min(max((t - self.t0) / self.duration, 0.0), 1.0)
        return self.q0 + (self.q1 - self.q0) * (0.5 - 0.5 * math.cos(math.pi * tau))

    def finish(self, reached: bool) -> None:
        self.active, self.reached = False, reached
        self.done.set()


class MoveHandle:
    """Handle of a ``move_jp``: ``wait()`` blocks (lockstep: advances the simulation)."""

    def __init__(self, arm: SimArm, move: JointMove | None):
        self._arm, self._move = arm, move

    def wait(self, timeout_s: float | None = None) -> bool:
        """True if the goal was reached; False on timeout (sim time in lockstep), hold or fault."""
        m = self._move
        if m is None:
            return False
        plant = self._arm._plant
        if plant.realtime:
            m.done.wait(timeout_s)
        else:
            t_end = plant.time_s + (timeout_s if timeout_s is not None else 1e9)
            while m.active and plant.time_s < t_end:
                plant.run(0.02)
        return m.reached

    def is_busy(self) -> bool:
        """True while the trajectory runs."""
        return self._move is not None and self._move.active
