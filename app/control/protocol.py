"""What every controller offers the session engine: the step result, the state, the Protocol.

:class:`app.control.controller.DDPMIController` implements :class:`Controller`; the
baselines (Yip & Camarillo 2014, an oracle, a model-based controller) will too. These names
are re-exported by :mod:`app.control.controller`.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from app.control.estimator import JacobianUpdate

#: every value of :attr:`StepOutput.status`
STATUSES = (
    "ok",
    "converged",
    "probing",
    "hold_invalid",
    "solver_failed",
    "fault_solver",
    "no_goal",
)


class StepOutput(NamedTuple):
    """One control call's result."""

    dtheta: np.ndarray
    """Increment to add to ``theta_reference``, ``(n,)`` joint units (zeros when holding)."""
    status: str
    """``ok``, ``converged``, ``probing``, ``hold_invalid`` (bad or missing features or
    joints), ``solver_failed``, ``fault_solver`` (too many consecutive failures) or
    ``no_goal``."""
    reason: str
    """Human-readable explanation ("" when there is nothing to say)."""


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """Snapshot of a controller after its last call (arrays are copies)."""

    J: np.ndarray
    """Estimated combined Jacobian Ĵ, ``(N, n)``, Γ units per joint unit."""
    theta_f: np.ndarray | None
    """Filtered joints θ_f, ``(n,)``; None before the first valid call."""
    gamma_f: np.ndarray | None
    """Features Γ of the filtered points, ``(N,)``; None before the first valid call."""
    gamma_d: np.ndarray | None
    """Goal Γd, ``(N,)``; None when no goal is set."""
    error: np.ndarray | None
    """e = Γ_f − Γd, ``(N,)``; None without goal or features."""
    ede: float
    """EDE ‖e‖ (Γ units, px for overlay); NaN without goal or features."""
    ymm: float
    """Yoshikawa manipulability √det(Ĵ Ĵᵀ) (0 for N > n)."""
    last_dtheta: np.ndarray
    """The Δθ returned by the last call, ``(n,)``."""
    last_update: JacobianUpdate | None
    """The last Broyden update attempt (None when the last call made none)."""
    converged: bool
    """EDE <= ε at the last call (control holds; it resumes when the error grows)."""
    probing: bool
    """A probing sequence is running (or pending until a goal is set)."""
    step_index: int
    """Number of ``step`` calls since construction or ``reset``."""
    consecutive_solver_failures: int
    """Failed solves in a row (0 after a successful one)."""
    residual: float
    """Prediction residual ‖ΔΓ − Ĵ Δθ‖ of the last update attempt (NaN if none)."""
    status: str
    """Status of the last call (see :class:`StepOutput`)."""
    reason: str
    """Reason of the last call."""
    feature_degenerate: bool
    """The feature function flagged its input degenerate (e.g. collinear points)."""
    solve_time_s: float
    """Time the QP solver took in the last call, s (0 when it did not run)."""
    lb: np.ndarray | None
    """Lower bounds on Δθ used in the last call, ``(n,)``."""
    ub: np.ndarray | None
    """Upper bounds on Δθ used in the last call, ``(n,)``."""


@runtime_checkable
class Controller(Protocol):
    """One call per control period: measured θ and feature points in, Δθ out."""

    def set_goal(self, gamma_d: np.ndarray) -> None:
        """Set the goal Γd, ``(N,)``."""
        ...

    def step(
        self,
        theta: np.ndarray,
        points: np.ndarray,
        *,
        valid: np.ndarray | None = None,
        theta_reference: np.ndarray | None = None,
    ) -> StepOutput:
        """Advance one control period (see :meth:`DDPMIController.step`)."""
        ...

    @property
    def state(self) -> ControllerState:
        """Snapshot after the last call."""
        ...

    def reset(self) -> None:
        """Forget everything learned (Ĵ, filters, counters); keep goal and constraints."""
        ...
