"""What the engine's collaborators share, declared: the per-session state and the engine's
side of the contract (:class:`EngineContext`).

The collaborators (command handlers, the control step, the watchdogs, goal handling, path
following) each take an :class:`EngineContext`; :class:`~app.backend.engine.core.SessionEngine`
is the one implementation. Nothing else of the engine is reachable from them.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any, Protocol

import numpy as np

from app.backend.engine.config import EngineConfig
from app.backend.engine.parts import SessionParts
from app.backend.engine.state import StateMachine
from app.backend.engine.telemetry import Phase, SessionEvent
from app.backend.goals.goal import Goal
from app.control.config import ControllerConfig


@dataclasses.dataclass
class SessionState:
    """The mutable state of one session (fresh on ``ChooseSession``)."""

    n_joints: int
    """Number of controlled inputs."""
    step_index: int = 0
    """Control steps run so far."""
    mode: str = "autonomy"
    """``autonomy`` or ``teleop``."""
    goal: Goal | None = None
    """The active goal."""
    waypoints: list[Goal] = dataclasses.field(default_factory=list)
    """Goals still to visit after this one."""
    controller: Any = None
    """The controller (:class:`app.control.protocol.Controller`), None until Start."""
    phase: Phase = Phase.IDLE
    """The phase label of the latest step."""
    nogo: tuple[tuple[float, float, float, float], ...] = ()
    """The operator's no-go rectangles, px."""
    jog_remaining: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    """Teleop increments not yet sent, per joint (rad or m)."""
    last_valid_t: float | None = None
    """Session time of the last usable features (None: not since autonomy began), s."""
    last_sample_index: int = -1
    """Index of the last feature sample used."""
    prev_status: str = ""
    """The controller's status in the previous autonomy step."""
    autonomy_step: int = -2
    """The last step that ran autonomy (a gap means autonomy restarted)."""

    def __post_init__(self) -> None:
        if self.jog_remaining.shape != (self.n_joints,):
            self.jog_remaining = np.zeros(self.n_joints)


class EngineContext(Protocol):
    """The engine as its collaborators see it."""

    config: EngineConfig
    parts: SessionParts
    session: SessionState
    machine: StateMachine
    controller_config: ControllerConfig
    arm_lock: threading.RLock

    @property
    def estopped(self) -> bool:
        """True after an E-stop until the next Enable."""
        ...

    @property
    def t_s(self) -> float:
        """Session time, s."""
        ...

    @property
    def period_s(self) -> float:
        """Control period, s."""
        ...

    def emit(self, kind: str, message: str, level: str = "info", **data: Any) -> SessionEvent:
        """Record an event (it goes out with the next step record)."""
        ...

    def fault(self, reason: str, **data: Any) -> None:
        """Enter FAULT: hold the arm and say why."""
        ...

    def hold(self) -> None:
        """Hold the arm and drop pending jogs."""
        ...

    def restart_estimate(self, goal: Goal) -> None:
        """A fresh controller for ``goal`` in the session (Ĵ from Ĵ(0)), phases from scratch."""
        ...


def rebase(controller: Any) -> None:
    """Re-base ``controller`` on the next measurement (no Broyden update across a gap)."""
    fn = getattr(controller, "rebase", None)
    if fn is not None:
        fn()
