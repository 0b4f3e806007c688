"""A kinematic arm with the dVRK's state machine: the simulated PSM without physics.

Each input follows its setpoint as a first-order lag, ``dq/dt = (q_sp - q) / tau``, integrated
exactly between queries (``q += (q_sp - q)(1 - e^{-dt/tau})``) on the given clock. It must be
enabled and homed before it moves; ``servo_jp`` is clipped to the limits, and a goal farther
than ``fault_threshold`` from the measured position faults the arm, as the dVRK's PID does.
Used by ``ddpmi dvrk-sim --physics kinematic``, the CRTK tests and ``ddpmi bench crtk``, where
the transport, not MuJoCo, is under test.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

import numpy as np

from app.backend.crtk.eventlog import EventLog
from app.backend.crtk.jointmap import JointMap
from app.interfaces.arm import ArmEvent, ArmFault, ArmState, JointLimits, JointState, OperatingState


@dataclasses.dataclass(frozen=True)
class KinematicArmConfig:
    """Inputs, limits and dynamics of a :class:`KinematicArm`."""

    joint_names: tuple[str, ...] = ("wrist_pitch", "wrist_yaw", "roll")
    """Names of the inputs."""
    lower: tuple[float, ...] = (-0.3927, -0.3927, -4.538)
    """Lower limits, rad or m."""
    upper: tuple[float, ...] = (0.3927, 0.3927, 4.538)
    """Upper limits, rad or m."""
    home: tuple[float, ...] = (0.0, 0.0, 0.0)
    """Home position, rad or m."""
    fault_threshold: tuple[float, ...] = (0.15, 0.15, 0.15)
    """|goal - measured| beyond which ``servo_jp`` faults the arm, rad or m."""
    tau_s: float = 0.02
    """First-order time constant of the tracking, s."""
    home_duration_s: float = 0.3
    """Duration of the homing trajectory, s."""
    move_speed: float = 1.0
    """Speed of ``move_jp`` trajectories, rad/s or m/s (per input, the slowest sets the time)."""

    @classmethod
    def from_joint_map(cls, jm: JointMap, **overrides: float) -> KinematicArmConfig:
        """Inputs, limits, home and fault thresholds of a joint map's ``[[input]]`` list."""
        limits = jm.input_limits
        a = np.abs(jm.matrix)
        threshold = [
            float(np.min(jm.tolerance[a[:, i] > 0] / a[a[:, i] > 0, i])) for i in range(a.shape[1])
        ]
        return cls(
            joint_names=jm.input_names,
            lower=tuple(limits.lower.tolist()),
            upper=tuple(limits.upper.tolist()),
            home=tuple(np.clip(jm.to_inputs(jm.home), limits.lower, limits.upper).tolist()),
            fault_threshold=tuple(threshold),
            **overrides,  # type: ignore[arg-type]
        )


class _Move:
    def __init__(
        self, arm: KinematicArm, start: np.ndarray, goal: np.ndarray, t0: float, duration: float
    ):
        self.arm, self.start, self.goal, self.t0, self.duration = arm, start, goal, t0, duration
        self.done = threading.Event()
        self.reached = False

    def at(self, t: float) -> np.ndarray:
        s = 1.0 if self.duration <= 0 else min(1.0, (t - self.t0) / self.duration)
        return self.start + s * (self.goal - self.start)

    def is_busy(self) -> bool:
        self.arm._update()
        return not self.done.is_set()

    def wait(self, timeout_s: float | None = None) -> bool:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.done.is_set():
            if deadline is not None and time.monotonic() > deadline:
                return False
            self.arm._update()
            self.done.wait(0.005)
        return self.reached


class KinematicArm:
    """An :class:`~app.interfaces.arm.Arm` with first-order joint tracking (see module docstring).

    Args:
        config: Inputs, limits, dynamics.
        clock: Time source, s (monotonic; tests may pass their own).
    """

    def __init__(
        self, config: KinematicArmConfig | None = None, clock: Callable[[], float] = time.monotonic
    ):
        self.config = c = config or KinematicArmConfig()
        self._clock = clock
        self._lower, self._upper = np.array(c.lower, float), np.array(c.upper, float)
        self._home = np.clip(np.array(c.home, float), self._lower, self._upper)
        self._threshold = np.array(c.fault_threshold, float)
        self._q = self._home.copy()
        self._sp = self._home.copy()
        self._t = clock()
        self._state = ArmState.DISABLED
        self._homed = False
        self._move: _Move | None = None
        self._lock = threading.RLock()
        self._events = EventLog()

    # --- time ----------------------------------------------------------------------------------
    def _update(self) -> None:
        with self._lock:
            now = self._clock()
            dt, self._t = max(0.0, now - self._t), now
            if self._state is not ArmState.ENABLED:
                return
            if self._move is not None:
                self._sp = self._move.at(now)
                if now >= self._move.t0 + self._move.duration:
                    self._move.reached = True
                    self._move.done.set()
                    self._move = None
            self._q = self._q + (self._sp - self._q) * (1.0 - np.exp(-dt / self.config.tau_s))

    def _end_move(self, reached: bool) -> None:
        if self._move is not None:
            self._move.reached = reached
            self._move.done.set()
            self._move = None

    # --- Arm protocol --------------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.config.joint_names

    @property
    def joint_limits(self) -> JointLimits:
        return JointLimits(lower=self._lower.copy(), upper=self._upper.copy())

    def measured_js(self) -> JointState:
        with self._lock:
            self._update()
            return JointState(self.joint_names, self._q.copy(), self._t, time.monotonic())

    def setpoint_js(self) -> JointState:
        with self._lock:
            self._update()
            return JointState(self.joint_names, self._sp.copy(), self._t, time.monotonic())

    def operating_state(self) -> OperatingState:
        with self._lock:
            self._update()
            return OperatingState(self._state, self._homed, self._move is not None)

    def servo_jp(self, q: np.ndarray) -> None:
        with self._lock:
            self._update()
            if not self.operating_state().ready:
                self._events.add("warning", "servo_jp, arm not ready", key="notready", every_s=1.0)
                return
            goal = np.clip(np.asarray(q, float), self._lower, self._upper)
            jump = np.abs(goal - self._q) > self._threshold
            if np.any(jump):
                self._fault(
                    "tracking error, mask (" + "".join("1" if j else "0" for j in jump) + ")"
                )
                return
            self._sp = goal

    def _fault(self, why: str) -> None:
        self._end_move(False)
        self._state = ArmState.FAULT
        self._sp = self._q.copy()
        self._events.add("error", why)

    def move_jp(self, q: np.ndarray) -> _Move:
        with self._lock:
            self._update()
            state = self.operating_state()
            if state.state is not ArmState.ENABLED or not state.is_homed:
                raise ArmFault(
                    f"move_jp, arm not ready ({state.state.value}, homed={state.is_homed})"
                )
            self._end_move(False)
            goal = np.clip(np.asarray(q, float), self._lower, self._upper)
            duration = float(np.max(np.abs(goal - self._sp))) / self.config.move_speed
            self._move = _Move(self, self._sp.copy(), goal, self._clock(), duration)
            return self._move

    def enable(self) -> None:
        with self._lock:
            self._update()
            if self._state is not ArmState.ENABLED:
                self._state, self._homed = ArmState.ENABLED, False
                self._sp = self._q.copy()

    def disable(self) -> None:
        with self._lock:
            self._update()
            self._end_move(False)
            self._state = ArmState.DISABLED
            self._sp = self._q.copy()

    def home(self) -> None:
        with self._lock:
            self._update()
            if self._state is not ArmState.ENABLED:
                raise ArmFault(f"home needs ENABLED (now {self._state.value})")
            self._end_move(False)
            duration = self.config.home_duration_s
            move = self._move = _Move(
                self, self._sp.copy(), self._home.copy(), self._clock(), duration
            )
        move.wait()
        with self._lock:
            if not move.reached:
                raise ArmFault(f"homing interrupted ({self._state.value})")
            self._homed = True

    def hold(self) -> None:
        with self._lock:
            self._update()
            self._end_move(False)

    def drain_events(self) -> list[ArmEvent]:
        return self._events.drain()

    def close(self) -> None:
        with self._lock:
            self._end_move(False)
