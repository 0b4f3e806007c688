"""The simulated arm: the dVRK's operating-state machine over the simulated drive.

Implements :class:`app.interfaces.arm.Arm` and :class:`app.interfaces.arm.Steppable`.

State machine (as the dVRK console): ``DISABLED --enable()--> ENABLED --home()--> homed``;
``servo_jp`` is accepted only when ENABLED, homed and not busy (a ``move_jp`` or homing in
progress); ``move_jp`` needs ENABLED and homed (homing itself uses it internally). A
``servo_jp`` goal further than the tracking tolerance from the measured position puts the
arm in FAULT (the dVRK's PID tracking-error fault); FAULT holds the motors and needs
``enable()`` and ``home()`` again. State errors are reported as events (CRTK ``error``),
never raised; malformed vectors (wrong shape, NaN) raise ``ValueError`` and change nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from app.interfaces.arm import ArmEvent, ArmState, JointLimits, JointState, OperatingState
from sim.actuation import InputSpec
from sim.moves import JointMove, MoveHandle, Plant


@dataclasses.dataclass(frozen=True)
class SimArmConfig:
    """Behaviour of the simulated arm."""

    name: str = "PSM1"
    """Arm name used in event messages (the dVRK's arm name)."""
    move_speed_fraction: float = 0.5
    """``move_jp`` average speed as a fraction of the motor slew limit (peak = pi/2 of it)."""
    min_move_s: float = 0.2
    """Shortest ``move_jp`` duration, s."""
    jump_threshold: tuple[float, ...] | None = None
    """Per-input tracking tolerance of ``servo_jp`` (m or rad); None = the robot's default."""
    home_timeout_s: float = 30.0
    """Homing gives up (FAULT) after this much simulation time, s."""


class SimArm:
    """CRTK-shaped arm over a simulated drive (see the module docstring)."""

    def __init__(
        self, plant: Plant, inputs: InputSpec, rates: np.ndarray, config: SimArmConfig | None = None
    ):
        """Args:
        plant: The world (clock, lock, motors, stepping).
        inputs: Names, limits, home and default jump tolerance.
        rates: ``(n,)`` motor slew limits (m/s or rad/s).
        config: Arm behaviour.
        """
        self._plant = plant
        self._inputs = inputs
        self._rates = np.asarray(rates, float)
        self.config = config or SimArmConfig()
        thr = self.config.jump_threshold
        self._jump = inputs.jump_threshold if thr is None else np.asarray(thr, float)
        if self._jump.shape != inputs.home.shape:
            raise ValueError(f"jump_threshold needs {inputs.home.size} values, got {thr}")
        self._state = ArmState.DISABLED
        self._homed = False
        self._homing = False
        self._setpoint = plant.motor_position().copy()
        self._move: JointMove | None = None
        self._events: list[ArmEvent] = []
        self._closed = False

    # --- protocol properties -----------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the controlled inputs."""
        return self._inputs.names

    @property
    def joint_limits(self) -> JointLimits:
        """Absolute limits of the controlled inputs."""
        return self._inputs.limits

    @property
    def home_position(self) -> np.ndarray:
        """The pose ``home()`` moves to, ``(n,)``."""
        return self._inputs.home.copy()

    # --- helpers -----------------------------------------------------------------------
    def _event(self, level: str, message: str) -> None:
        self._events.append(ArmEvent(level, f"{self.config.name}: {message}", time.monotonic()))

    def _js(self, q: np.ndarray) -> JointState:
        return JointState(
            self.joint_names, np.array(q, float), self._plant.time_s, time.monotonic()
        )

    def _check(self, q: np.ndarray, what: str) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != self._inputs.home.shape or not np.all(np.isfinite(q)):
            raise ValueError(
                f"{what}: expected {self._inputs.home.size} finite values {self.joint_names}, got {q!r}"
            )
        return self._inputs.limits.clip(q)

    def target(self, t: float) -> np.ndarray:
        """Motor target at sim time ``t`` (called by the world every physics step, under the lock)."""
        m = self._move
        if m is not None and m.active:
            if t >= m.t0 + m.duration:
                self._setpoint = m.q1.copy()
                self._move = None
                m.finish(True)
            else:
                self._setpoint = m.point(t)
        return self._setpoint

    def _cancel_move(self) -> None:
        if self._move is not None:
            self._move.finish(False)
            self._move = None

    # --- CRTK --------------------------------------------------------------------------
    def operating_state(self) -> OperatingState:
        """Current CRTK operating state."""
        with self._plant.lock:
            busy = self._homing or (self._move is not None and self._move.active)
            return OperatingState(self._state, self._homed, busy)

    def measured_js(self) -> JointState:
        """Motor positions (the drive side, as the dVRK's encoders report)."""
        with self._plant.lock:
            return self._js(self._plant.motor_position())

    def setpoint_js(self) -> JointState:
        """The position the motors are driven towards."""
        with self._plant.lock:
            return self._js(self._setpoint)

    def enable(self) -> None:
        """DISABLED or FAULT -> ENABLED (homing cleared); no-op when already enabled."""
        with self._plant.lock:
            if self._state is ArmState.ENABLED:
                return
            self._state, self._homed = ArmState.ENABLED, False
            self._setpoint = self._plant.motor_position().copy()
            self._event("info", "ENABLED")

    def disable(self) -> None:
        """Any state -> DISABLED: the move stops, the motors hold where they are."""
        with self._plant.lock:
            self._cancel_move()
            self._state, self._homed = ArmState.DISABLED, False
            self._setpoint = self._plant.motor_position().copy()
            self._event("info", "DISABLED")

    def _fault(self, message: str) -> None:
        self._cancel_move()
        self._state, self._homed = ArmState.FAULT, False
        self._setpoint = self._plant.motor_position().copy()
        self._event("error", f"{message}; FAULT (enable and home to recover)")

    def hold(self) -> None:
        """Stop a move or the stream and hold the measured position."""
        with self._plant.lock:
            self._cancel_move()
            self._setpoint = self._plant.motor_position().copy()

    def _start_move(self, q: np.ndarray) -> JointMove:
        start = self._setpoint.copy()
        duration = float(
            np.max(np.abs(q - start) / (self.config.move_speed_fraction * self._rates))
        )
        move = JointMove(start, q, self._plant.time_s, max(duration, self.config.min_move_s))
        self._cancel_move()
        self._move = move
        return move

    def move_jp(self, q: np.ndarray) -> MoveHandle:
        """Interpolated move to ``q`` (clipped to the limits); needs ENABLED and homed."""
        q = self._check(q, "move_jp")
        with self._plant.lock:
            if self._state is not ArmState.ENABLED or not self._homed or self._homing:
                self._event("error", f"move_jp rejected: arm is {self._state}, homed={self._homed}")
                return MoveHandle(self, None)
            return MoveHandle(self, self._start_move(q))

    def home(self) -> None:
        """Move to the home pose and mark the arm homed (blocking); needs ENABLED."""
        with self._plant.lock:
            if self._state is not ArmState.ENABLED:
                self._event("error", f"home rejected: arm is {self._state} (enable first)")
                return
            self._homing, self._homed = True, False
            handle = MoveHandle(self, self._start_move(self._inputs.home.copy()))
            self._event("info", "homing")
        try:
            reached = handle.wait(self.config.home_timeout_s)
        finally:
            with self._plant.lock:
                self._homing = False
        with self._plant.lock:
            if reached and self._state is ArmState.ENABLED:
                self._homed = True
                self._event("info", "homed")
            elif self._state is ArmState.ENABLED:
                self._fault("homing did not finish")

    def servo_jp(self, q: np.ndarray) -> None:
        """Stream a position goal (clipped); ignored unless ready; FAULT on a jump."""
        q = self._check(q, "servo_jp")
        with self._plant.lock:
            if self._state is not ArmState.ENABLED or not self._homed or self._homing or self._move:
                self._event(
                    "error",
                    f"servo_jp ignored: arm not ready (state {self._state}, homed={self._homed}, "
                    f"busy={self._homing or self._move is not None})",
                )
                return
            jump = np.abs(q - self._plant.motor_position())
            if np.any(jump > self._jump):
                i = int(np.argmax(jump / self._jump))
                self._fault(
                    f"servo_jp jump of {jump[i]:.4g} on {self.joint_names[i]} exceeds the "
                    f"tracking tolerance {self._jump[i]:.4g}"
                )
                return
            self._setpoint = q

    def drain_events(self) -> list[ArmEvent]:
        """Events since the last call."""
        with self._plant.lock:
            out, self._events = self._events, []
        return out

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of simulation time pass (lockstep: steps physics now)."""
        if duration_s < 0 or not math.isfinite(duration_s):
            raise ValueError(f"advance: duration must be finite and >= 0 s, got {duration_s}")
        self._plant.run(duration_s)

    def reset(self) -> None:
        """Back to DISABLED at the current motor position (after a world reset)."""
        with self._plant.lock:
            self._cancel_move()
            self._state, self._homed, self._homing = ArmState.DISABLED, False, False
            self._setpoint = self._plant.motor_position().copy()
            self._events.clear()

    def close(self) -> None:
        """Stop motion; idempotent (the world owns the physics thread)."""
        if not self._closed:
            self._closed = True
            self.hold()
