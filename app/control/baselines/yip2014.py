r"""Yip & Camarillo (2014), "Model-less feedback control of continuum manipulators in
constrained environments" (IEEE T-RO 30(4)), as the benchmark's ``yip2014`` baseline.

Per control call (θ and the points low-pass filtered as in DD-PMI):

1. gated Broyden update, Ĵ ← Ĵ + α (ΔΓ − ĴΔθ) Δθᵀ / (ΔθᵀΔθ), α = 0.5, only once both the
   actuators (‖Δθ/Δθmax‖ ≥ gate) and the tip (‖ΔΓ‖ ≥ min motion) moved; smaller motions
   accumulate;
2. a proportional task step Δx_d = sat(−K_p e, s_max);
3. the minimum-effort step with the task as a near-hard equality:

.. math::

    Δθ = \arg\min \tfrac12 \|W^{-1} Δθ\|^2 + \tfrac{ρ}{2} \|Ĵ Δθ - Δx_d\|^2
    \quad\text{s.t.}\quad lb \le Δθ \le ub,\ GΔθ \le h,\qquad W = \mathrm{diag}(Δθ_{max})

   solved as the least squares ``[√ρ Ĵ; W⁻¹] Δθ ≈ [√ρ Δx_d; 0]`` (:func:`constrained_step`).

Ĵ(0) is measured by wiggling each actuator once (the original's initialisation).

Deviations from the original (see docs/design/control.md; the PDF was not available,
so the law is rebuilt from a teaching implementation that quotes its eqs. 8-10):

* no tension sensing: the original minimises tendon tension ‖τ + K_τ Δq‖² subject to
  τ ≥ τ_min; here the effort is the actuator motion weighted by the step bound;
* the task equality ĴΔq = Δx_d is a penalty with ρ = 1e4 (stays feasible when the
  bounds make the equality impossible; the original has it hard);
* task space is image pixels (the original: 3-D tip position from a tracker);
* DAQP instead of a generated solver (CVXGEN, from memory);
* the same low-pass filter as DD-PMI on θ and Γ (the original's filtering is not known);
* the re-wiggle on stall (the known remedy when a blocked motion drives a column to zero)
  is optional and off by default.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.control.baselines.yip_config import YipConfig
from app.control.config import ControllerConfig, J0Config
from app.control.constraints import Bounds
from app.control.controller import DDPMIController
from app.control.estimator import JacobianUpdate
from app.control.features import FeatureFunction
from app.control.step import StepResult, constrained_step


def task_step(e: np.ndarray, kp: float, s_max: float) -> np.ndarray:
    """Δx_d = −K_p e, scaled down to ‖Δx_d‖ <= s_max (Γ units)."""
    dx = -kp * np.asarray(e, dtype=float)
    norm = float(np.linalg.norm(dx))
    return dx if norm <= s_max else dx * (s_max / norm)


def min_effort_problem(
    J: np.ndarray, dx_d: np.ndarray, weights: np.ndarray, rho: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(R, c)`` with ‖RΔθ + c‖² = ‖W⁻¹Δθ‖² + ρ‖ĴΔθ − Δx_d‖² (the form constrained_step takes)."""
    n = J.shape[1]
    R = np.vstack([math.sqrt(rho) * J, np.diag(1.0 / weights)])
    c = np.concatenate([-math.sqrt(rho) * dx_d, np.zeros(n)])
    return R, c


def min_effort_step(
    J: np.ndarray,
    dx_d: np.ndarray,
    weights: np.ndarray,
    rho: float,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
    *,
    backend: str = "daqp",
) -> StepResult:
    """argmin ‖W⁻¹Δθ‖² + ρ‖ĴΔθ − Δx_d‖² s.t. lb ≤ Δθ ≤ ub, GΔθ ≤ h; Δθ in joint units.

    Solved in z = W⁻¹Δθ (each joint in units of its step bound), the same problem: in joint
    units the cm3's shape Jacobian (4e5 px per m of tendon) beside its roll column made the
    Hessian so ill-conditioned that DAQP hit its iteration limit (exitflag -4).
    """
    w = np.asarray(weights, dtype=float)
    R, c = min_effort_problem(J, dx_d, w, rho)
    res = constrained_step(
        R * w, c, lb / w, ub / w, None if G is None else G * w, h, backend=backend
    )
    return res._replace(dtheta=res.dtheta * w)


def ddpmi_form(config: YipConfig) -> ControllerConfig:
    """The DD-PMI machinery's configuration for Yip's loop: α as β, the wiggle as probing,
    the actuator gate, stall re-wiggle as re-probe (filter, ε, bounds and solver shared)."""
    return ControllerConfig(
        beta=config.alpha,
        j0=J0Config(
            mode="probe",
            probe_settle_calls=config.probe_settle_calls,
            probe_min_motion=config.probe_min_motion,
        ),
        eps=config.eps,
        filter_lambda=config.filter_lambda,
        period_s=config.period_s,
        step_max=tuple(config.step_max),
        qp_backend=config.qp_backend,
        gate_fraction=config.gate_fraction,
        stall_reprobe=config.stall_rewiggle,
        stall_window=config.stall_window,
        stall_improvement=config.stall_improvement,
        max_consecutive_solver_failures=config.max_consecutive_solver_failures,
    )


class YipCamarilloController(DDPMIController):
    """Model-less control after Yip & Camarillo 2014 (implements :class:`~app.control.Controller`).

    It shares DD-PMI's filters, probing (the wiggle), reset, setters and state, and replaces
    two pieces: the update gate on the tip's motion and the minimum-effort step.
    """

    def __init__(
        self,
        config: YipConfig,
        feature: FeatureFunction,
        n_joints: int,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        coupling: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Args:
        config: the parameters (:class:`YipConfig`).
        feature: Γ(v).
        n_joints: n.
        limits: absolute joint limits ``(lower, upper)``, each ``(n,)``, or None.
        coupling: the arm's absolute input coupling ``(A, b)``, ``A θ <= b``, or None.

        Raises:
            ValueError: on inconsistent sizes or limits.
        """
        if len(config.step_max) != n_joints:
            raise ValueError(f"step_max has {len(config.step_max)} entries for {n_joints} joints")
        self._yip = config
        super().__init__(ddpmi_form(config), feature, n_joints, limits, coupling=coupling)

    @property
    def config(self) -> YipConfig:  # type: ignore[override]
        """The current parameters."""
        return self._yip

    def set_config(self, config: YipConfig | ControllerConfig) -> None:
        """Take a :class:`YipConfig`, or the shared fields (ε, Λ, dt, Δθmax, solver) of a
        DD-PMI ``ControllerConfig`` (what the console's parameter panel sends)."""
        if not isinstance(config, YipConfig):
            step_max = config.step_max if config.step_max is not None else self._yip.step_max
            config = dataclasses.replace(
                self._yip,
                eps=config.eps,
                filter_lambda=config.filter_lambda,
                period_s=config.period_s,
                step_max=tuple(step_max),
                qp_backend=config.qp_backend,
            )
        if len(config.step_max) != self._n:
            raise ValueError(f"step_max has {len(config.step_max)} entries for {self._n} joints")
        self._yip = config
        super().set_config(ddpmi_form(config))

    def _update_jacobian(self, dtheta: np.ndarray, dgamma: np.ndarray) -> JacobianUpdate:
        """Update only once the tip moved too (‖ΔΓ‖ >= min motion); smaller motions accumulate."""
        if float(np.linalg.norm(dgamma)) < self._yip.min_feature_motion:
            return JacobianUpdate(self._J, False, "not_informative")
        return super()._update_jacobian(dtheta, dgamma)

    def _solve_step(
        self, e: np.ndarray, bounds: Bounds, G: np.ndarray | None, h: np.ndarray | None
    ) -> StepResult:
        """The minimum-effort step towards the proportional task step Δx_d."""
        cfg = self._yip
        dx_d = task_step(e, cfg.kp, cfg.max_task_step)
        w = np.asarray(cfg.step_max, dtype=float)
        return min_effort_step(
            self._J, dx_d, w, cfg.rho, bounds.lb, bounds.ub, G, h, backend=cfg.qp_backend
        )
