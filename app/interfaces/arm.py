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
    * An arm whose joints are more than the inputs (a dVRK PSM) may also implement
      :class:`PublishesAllJoints`, so recordings hold its joints as it names them.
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
    velocity: np.ndarray | None = None
    """Shape ``(n,)`` rad/s or m/s, when the arm reports it (None: not reported)."""
    effort: np.ndarray | None = None
    """Shape ``(n,)`` N m or N, when the arm reports it (None: not reported)."""


@dataclasses.dataclass(frozen=True)
class ArmJointStates:
    """Every joint of the arm as the arm itself publishes it (a dVRK PSM: all ``N`` joints
    under the dVRK's names), not only the controller's ``n`` inputs."""

    measured: JointState
    """The arm's latest ``measured_js``."""
    setpoint: JointState
    """The arm's latest ``setpoint_js``."""
    servo: JointState | None = None
    """The latest ``servo_jp`` sent to the arm (all its joints; ``stamp_s`` is Unix send
    time), or None before the first."""


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Absolute position limits of the controlled inputs, and the actuator's coupling rows.

    The coupling ``A q <= b`` states an actuator fact the box cannot (e.g. an antagonistic
    cable pair on two discs never both goes slack: ``-(q_a + q_b) <= -2 slack``); it is the
    paper's joint-space inequality, in absolute inputs. Every command passes :meth:`clip`.
    """

    lower: np.ndarray
    """Shape ``(n,)``; rad or m."""
    upper: np.ndarray
    """Shape ``(n,)``; rad or m."""
    A: np.ndarray | None = None
    """Coupling rows ``(m, n)`` of ``A q <= b`` (None: the box only)."""
    b: np.ndarray | None = None
    """Coupling bounds ``(m,)``, in the rows' units (None: the box only)."""

    def __post_init__(self) -> None:
        if (self.A is None) != (self.b is None):
            raise ValueError("JointLimits: A and b must be given together")
        if self.A is not None:
            A, b = (
                np.atleast_2d(np.asarray(self.A, float)),
                np.atleast_1d(np.asarray(self.b, float)),
            )
            n = np.shape(self.lower)[0]
            if A.shape != (b.shape[0], n) or not (np.isfinite(A).all() and np.isfinite(b).all()):
                raise ValueError(f"JointLimits: A must be finite (m, {n}), b (m,): {A}, {b}")
            if (np.linalg.norm(A, axis=1) == 0).any():
                raise ValueError("JointLimits: a coupling row of A is zero")
            object.__setattr__(self, "A", A)
            object.__setattr__(self, "b", b)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clip ``q`` into ``[lower, upper]``, then into ``A q <= b`` (alternating projections
        onto each half-space and the box; exact for one row away from the box's corners)."""
        q = np.asarray(np.clip(q, self.lower, self.upper), dtype=float)
        if self.A is None or self.b is None:
            return q
        for _ in range(20):
            excess = self.A @ q - self.b
            if (excess <= 1e-12).all():
                break
            for a, x in zip(self.A, excess, strict=True):
                if x > 0.0:
                    q = q - x / np.dot(a, a) * a
            q = np.clip(q, self.lower, self.upper)
        return q

    def coupling_margin(self, q: np.ndarray) -> np.ndarray:
        """``b - A q`` ``(m,)`` (>= 0 when ``q`` satisfies the coupling; empty without rows)."""
        if self.A is None or self.b is None:
            return np.zeros(0)
        margin: np.ndarray = self.b - self.A @ np.asarray(q, float)
        return margin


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
class PublishesAllJoints(Protocol):
    """Optional: an arm with more joints than the controller's inputs (a dVRK PSM)."""

    def all_joint_states(self) -> ArmJointStates | None:
        """Every joint as the arm publishes it; None before its first ``measured_js``."""
        ...


@runtime_checkable
class Steppable(Protocol):
    """An arm whose time the caller advances (the simulator in lockstep mode)."""

    def advance(self, duration_s: float) -> None:
        """Advance the arm's clock (and physics) by ``duration_s`` seconds."""
        ...
