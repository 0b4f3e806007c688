"""The arm protocol (shaped after CRTK) and its value types.

The simulated arm (:mod:`sim.arm`) and the dVRK bridge (:mod:`app.backend.crtk`) both
implement :class:`Arm`; the session engine only ever talks to this protocol.

Conventions:
    * Joint vectors are the *controlled inputs* only (``n`` of them, ordered as
      :attr:`Arm.joint_names`), in the joint's own unit (rad for angles, m for
      tendon displacement or insertion).
    * Stamps are seconds on the arm's own clock (simulation time in the simulator,
      the ROS header stamp for CRTK); ``received_s`` is the local ``time.monotonic()``
      at which the data arrived, used for staleness checks.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Protocol, runtime_checkable

import numpy as np


class ArmState(enum.StrEnum):
    """CRTK operating states (upper case, as on the dVRK)."""

    DISABLED = "DISABLED"
    ENABLED = "ENABLED"
    PAUSED = "PAUSED"
    FAULT = "FAULT"


@dataclasses.dataclass(frozen=True)
class OperatingState:
    """CRTK ``operating_state``: the state plus the ``is_homed`` and ``is_busy`` flags."""

    state: ArmState
    """DISABLED, ENABLED, PAUSED or FAULT."""
    is_homed: bool
    """True once ``home()`` has completed since the last enable."""
    is_busy: bool
    """True while a ``move_jp`` trajectory (or homing) is running."""

    @property
    def ready(self) -> bool:
        """ENABLED, homed and not busy: the only state in which servo commands are accepted."""
        return self.state is ArmState.ENABLED and self.is_homed and not self.is_busy


@dataclasses.dataclass(frozen=True)
class JointState:
    """Positions of the controlled inputs at one instant."""

    name: tuple[str, ...]
    """Joint names, as :attr:`Arm.joint_names`."""
    position: np.ndarray
    """Shape ``(n,)``; rad or m per joint."""
    stamp_s: float
    """Time of the measurement on the arm's clock, s."""
    received_s: float
    """Local ``time.monotonic()`` when this state arrived, s."""


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Absolute position limits of the controlled inputs."""

    lower: np.ndarray
    """Shape ``(n,)``; rad or m."""
    upper: np.ndarray
    """Shape ``(n,)``; rad or m."""

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clip ``q`` into ``[lower, upper]`` element-wise."""
        clipped: np.ndarray = np.clip(q, self.lower, self.upper)
        return clipped


@dataclasses.dataclass(frozen=True)
class ArmEvent:
    """A message from the arm: CRTK ``error``/``warning``/``status`` or a state change."""

    level: str
    """``"error"``, ``"warning"`` or ``"info"``."""
    message: str
    """Human-readable text, e.g. ``"PSM1: servo_jp, arm not ready"``."""
    stamp_s: float
    """Local ``time.monotonic()`` when the event was raised, s."""


class ArmFault(RuntimeError):
    """Raised when a command cannot be honoured because the arm is in FAULT or unreachable."""


@runtime_checkable
class MoveHandle(Protocol):
    """A running ``move_jp`` trajectory."""

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the move ends; True if it reached its goal, False on timeout or fault."""
        ...

    def is_busy(self) -> bool:
        """True while the trajectory is still running."""
        ...


@runtime_checkable
class Arm(Protocol):
    """A CRTK-shaped arm whose controlled inputs the session engine commands."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the ``n`` controlled inputs."""
        ...

    @property
    def joint_limits(self) -> JointLimits:
        """Absolute limits of the controlled inputs."""
        ...

    def measured_js(self) -> JointState:
        """Latest measured positions."""
        ...

    def setpoint_js(self) -> JointState:
        """Latest setpoint (what the arm's low-level controller is tracking)."""
        ...

    def servo_jp(self, q: np.ndarray) -> None:
        """Stream an absolute position goal, shape ``(n,)``; ignored unless ready.

        Implementations clip ``q`` to :attr:`joint_limits`; a jump beyond the arm's
        tracking tolerance puts the arm in FAULT (as the dVRK's PID does).
        """
        ...

    def move_jp(self, q: np.ndarray) -> MoveHandle:
        """Start an interpolated move to ``q``; returns a handle with ``wait()``."""
        ...

    def operating_state(self) -> OperatingState:
        """Current CRTK operating state."""
        ...

    def enable(self) -> None:
        """Request ENABLED (from DISABLED or FAULT); homing is cleared."""
        ...

    def disable(self) -> None:
        """Request DISABLED; motion stops."""
        ...

    def home(self) -> None:
        """Home the arm (blocking until homed or failed); requires ENABLED."""
        ...

    def hold(self) -> None:
        """Stop streaming and hold the current setpoint."""
        ...

    def drain_events(self) -> list[ArmEvent]:
        """Return and clear the events raised since the last call."""
        ...

    def close(self) -> None:
        """Release resources (threads, connections, renderers); idempotent."""
        ...


@runtime_checkable
class Steppable(Protocol):
    """An arm whose time the caller advances (the simulator in lockstep mode)."""

    def advance(self, duration_s: float) -> None:
        """Advance the arm's clock (and physics) by ``duration_s`` seconds."""
        ...
