r"""The DD-PMI step law with Ĵ replaced, every call, by a Jacobian someone else provides.

Both reference controllers of the benchmark are this one law with a different provider:

* ``oracle`` (:mod:`app.control.baselines.oracle`): the simulator's true Jacobian
  dΓ/dθ at the current state (finite differences of the settled pose): the upper bound
  of any Jacobian estimator under the same step law;
* ``pmd`` (:mod:`app.control.baselines.pmd`): the Jacobian of a nominal kinematic model
  plus the true camera calibration: the classical a-priori model-dependent approach.

Everything but the estimate is :class:`~app.control.controller.DDPMIController`'s:
the same low-pass filter on θ and the points, the same ε, step box, joint limits and
inequalities, and the same step

.. math:: Δθ = \arg\min \|J(θ)\,Δθ + e\|^2 \quad \text{s.t. bounds},\ GΔθ \le h

so a difference in the results is the difference between the Jacobians alone. The inner
controller runs with β = 0 and no probing, so it never changes the provided Jacobian.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable

import numpy as np

from app.control.config import ControllerConfig, J0Config
from app.control.constraints import FeatureConstraint
from app.control.controller import DDPMIController
from app.control.features import FeatureFunction
from app.control.protocol import ControllerState, StepOutput

JacobianFn = Callable[[np.ndarray], np.ndarray]
"""θ ``(n,)`` joint units -> J ``(N, n)`` in Γ units per joint unit (may raise)."""


def frozen_estimator(config: ControllerConfig) -> ControllerConfig:
    """``config`` with every learning feature off: β = 0, no probe, no gate, no re-probe."""
    return dataclasses.replace(
        config,
        beta=0.0,
        j0=J0Config(mode="ones"),
        gate_fraction=0.0,
        reject_ratio=0.0,
        stall_reprobe=False,
    )


class KnownJacobianController:
    """DD-PMI's step with a provided Jacobian (implements :class:`~app.control.Controller`)."""

    def __init__(
        self,
        config: ControllerConfig,
        feature: FeatureFunction,
        n_joints: int,
        jacobian_fn: JacobianFn,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        name: str = "known",
        coupling: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Args:
        config: filter, ε, step box and solver (its learning fields are ignored).
        feature: Γ(v), the same function the provider differentiates.
        n_joints: n.
        jacobian_fn: θ -> J, called once per valid step with the measured (raw) θ.
        limits: absolute joint limits ``(lower, upper)``, each ``(n,)``, or None.
        name: label used in reasons (``oracle``, ``pmd``).
        coupling: the arm's absolute input coupling ``(A, b)``, ``A θ <= b``, or None.

        Raises:
            ValueError: on inconsistent sizes or limits (as DDPMIController).
        """
        self._inner = DDPMIController(
            frozen_estimator(config), feature, n_joints, limits, coupling=coupling
        )
        self._fn = jacobian_fn
        self._n, self._N = int(n_joints), int(feature.dim)
        self._name = name
        self._failures = 0
        self._max_failures = config.max_consecutive_solver_failures
        self._last: StepOutput | None = None
        self.jacobian_calls = 0
        """Number of provider calls (each one costs the provider's time)."""

    # --- the Controller protocol ---------------------------------------------------------
    def set_goal(self, gamma_d: np.ndarray) -> None:
        """Set Γd, ``(N,)`` (finite)."""
        self._inner.set_goal(gamma_d)

    def clear_goal(self) -> None:
        """Remove the goal."""
        self._inner.clear_goal()

    def set_config(self, config: ControllerConfig) -> None:
        """New filter / ε / step box; learning fields stay off."""
        self._inner.set_config(frozen_estimator(config))
        self._max_failures = config.max_consecutive_solver_failures

    def set_joint_constraints(self, A: np.ndarray | None, b: np.ndarray | None) -> None:
        """The paper's A Δθ <= b."""
        self._inner.set_joint_constraints(A, b)

    def set_feature_constraints(self, constraints: Iterable[FeatureConstraint]) -> None:
        """Feature-space constraints (linearised with the provided J)."""
        self._inner.set_feature_constraints(constraints)

    def reset(self) -> None:
        """Forget the filters and counters; keep goal and constraints."""
        self._inner.reset()
        self._failures = 0
        self._last = None

    def step(
        self,
        theta: np.ndarray,
        points: np.ndarray,
        *,
        valid: np.ndarray | None = None,
        theta_reference: np.ndarray | None = None,
    ) -> StepOutput:
        """Ask the provider for J(θ), then run DD-PMI's step with it.

        A provider that raises or returns a non-finite or misshaped J makes this call hold
        (``solver_failed``; ``fault_solver`` after too many in a row), as a failed solve does.
        """
        theta_arr = np.asarray(theta, dtype=float)
        J = None
        if theta_arr.shape == (self._n,) and math.isfinite(float(theta_arr @ theta_arr)):
            try:
                self.jacobian_calls += 1
                J = np.asarray(self._fn(theta_arr.copy()), dtype=float)
            except Exception as exc:  # noqa: BLE001 - a provider failure must not kill the loop
                return self._provider_failed(f"{type(exc).__name__}: {exc}")
            if J.shape != (self._N, self._n) or not np.isfinite(J).all():
                return self._provider_failed(f"J has shape {J.shape} or non-finite entries")
            self._inner.set_jacobian(J)
        out = self._inner.step(theta, points, valid=valid, theta_reference=theta_reference)
        if out.status == "ok":
            self._failures = 0
        self._last = None
        return out

    def _provider_failed(self, why: str) -> StepOutput:
        self._failures += 1
        status = "fault_solver" if self._failures >= self._max_failures else "solver_failed"
        self._last = StepOutput(np.zeros(self._n), status, f"{self._name} Jacobian: {why}")
        return self._last

    @property
    def state(self) -> ControllerState:
        """The inner controller's snapshot (J is the provided Jacobian)."""
        s = self._inner.state
        if self._last is not None:
            s = dataclasses.replace(
                s,
                status=self._last.status,
                reason=self._last.reason,
                last_dtheta=self._last.dtheta.copy(),
                consecutive_solver_failures=self._failures,
                converged=False,
            )
        return s

    @property
    def jacobian(self) -> np.ndarray:
        """The last provided J, ``(N, n)``."""
        return self._inner.jacobian
