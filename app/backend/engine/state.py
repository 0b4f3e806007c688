"""The engine's state machine: the one place where the session state changes.

States mirror CRTK and the dVRK console::

    DISABLED -> ENABLED -> HOMED -> RUNNING <-> CONVERGED
                                      |  ^
                                      v  |
                                     PAUSED

and FAULT (arm fault, tracking lost beyond a timeout, repeated solver failures, E-stop) from
anywhere. Enable (-> ENABLED), Disable (-> DISABLED) and a fault are allowed from every
state; :meth:`StateMachine.follow_arm` takes the arm's own state when a session is (re)built.
Every other change is checked against :data:`TRANSITIONS`.
"""

from __future__ import annotations

from app.backend.engine.telemetry import EngineState
from app.interfaces.arm import ArmState, OperatingState

S = EngineState

#: State -> the states it may be entered from (ENABLED, DISABLED and FAULT: from any).
TRANSITIONS: dict[EngineState, frozenset[EngineState]] = {
    S.ENABLED: frozenset(S),
    S.DISABLED: frozenset(S),
    S.FAULT: frozenset(S),
    S.HOMED: frozenset({S.ENABLED, S.HOMED, S.RUNNING, S.PAUSED, S.CONVERGED}),
    S.RUNNING: frozenset({S.HOMED, S.PAUSED, S.CONVERGED, S.RUNNING}),
    S.PAUSED: frozenset({S.RUNNING, S.CONVERGED}),
    S.CONVERGED: frozenset({S.RUNNING}),
}

#: States in which the engine streams commands to the arm.
ACTIVE = (S.RUNNING, S.CONVERGED)

#: States in which a goal may be driven (Start, Jog).
CAN_START = (S.HOMED, S.PAUSED, S.CONVERGED, S.RUNNING)


class IllegalTransition(RuntimeError):
    """A change of state that :data:`TRANSITIONS` does not allow (a bug, never an input)."""


class StateMachine:
    """The session state and, in FAULT, why."""

    def __init__(self) -> None:
        self._state = S.DISABLED
        self._fault_reason = ""

    @property
    def state(self) -> EngineState:
        """The current state."""
        return self._state

    @property
    def fault_reason(self) -> str:
        """Why the engine is in FAULT (``""`` otherwise)."""
        return self._fault_reason if self._state is S.FAULT else ""

    @property
    def active(self) -> bool:
        """RUNNING or CONVERGED: the engine streams commands."""
        return self._state in ACTIVE

    def to(self, new: EngineState) -> None:
        """Enter ``new`` (not FAULT: :meth:`fault`).

        Raises:
            IllegalTransition: when ``new`` may not be entered from the current state.
        """
        if new is S.FAULT:
            raise IllegalTransition("enter FAULT through fault(reason)")
        if self._state not in TRANSITIONS[new]:
            raise IllegalTransition(f"{self._state.value} -> {new.value}")
        self._state = new
        if new is S.ENABLED:
            self._fault_reason = ""

    def fault(self, reason: str) -> bool:
        """Enter FAULT for ``reason``; False (and the first reason kept) when already in it."""
        if self._state is S.FAULT:
            return False
        self._state, self._fault_reason = S.FAULT, reason
        return True

    def estop(self) -> None:
        """Enter FAULT for an E-stop (whatever the state and an earlier reason)."""
        self._state, self._fault_reason = S.FAULT, "E-STOP"

    def follow_arm(self, op: OperatingState) -> None:
        """Take the arm's state (a new session): FAULT, HOMED, ENABLED or DISABLED."""
        self._fault_reason = ""
        if op.state is ArmState.FAULT:
            self._state = S.FAULT
        elif op.state is ArmState.ENABLED:
            self._state = S.HOMED if op.is_homed else S.ENABLED
        else:
            self._state = S.DISABLED
