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
from collections.abc import Iterable

import numpy as np

from app.control.baselines.yip_config import YipConfig
from app.control.config import ControllerConfig
from app.control.constraints import (
    Bounds,
    FeatureConstraint,
    LinearInequality,
    stack,
    step_bounds,
)
from app.control.estimator import JacobianUpdate, broyden_update
from app.control.features import FeatureFunction, feature_error
from app.control.filters import LowPass
from app.control.metrics import ede as ede_of
from app.control.metrics import ymm
from app.control.probing import Prober, StallMonitor
from app.control.protocol import ControllerState, StepOutput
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
    res = constrained_step(R * w, c, lb / w, ub / w, None if G is None else G * w, h,
                           backend=backend)  # fmt: skip
    return res._replace(dtheta=res.dtheta * w)


class YipCamarilloController:
    """Model-less control after Yip & Camarillo 2014 (implements :class:`~app.control.Controller`)."""

    def __init__(
        self,
        config: YipConfig,
        feature: FeatureFunction,
        n_joints: int,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Args:
        config: the parameters (:class:`YipConfig`).
        feature: Γ(v).
        n_joints: n.
        limits: absolute joint limits ``(lower, upper)``, each ``(n,)``, or None.

        Raises:
            ValueError: on inconsistent sizes or limits.
        """
        self._n, self._N, self._M = int(n_joints), int(feature.dim), int(feature.num_points)
        if len(config.step_max) != self._n:
            raise ValueError(f"step_max has {len(config.step_max)} entries for {self._n} joints")
        self._feature = feature
        self._limits = None
        if limits is not None:
            lo, hi = (np.asarray(x, dtype=float) for x in limits)
            if lo.shape != (self._n,) or hi.shape != (self._n,) or not (lo <= hi).all():
                raise ValueError(f"joint limits need shape ({self._n},) and lower <= upper")
            self._limits = (lo, hi)
        self._joint_ineq: LinearInequality | None = None
        self._feature_constraints: tuple[FeatureConstraint, ...] = ()
        self._gamma_d: np.ndarray | None = None
        self._set(config)
        self.reset()

    def _set(self, cfg: YipConfig) -> None:
        self._cfg = cfg
        self._w = np.array(cfg.step_max, dtype=float)
        self._stall = StallMonitor(cfg.stall_window, cfg.stall_improvement)

    # --- configuration -------------------------------------------------------------------
    @property
    def config(self) -> YipConfig:
        """The current parameters."""
        return self._cfg

    def set_config(self, config: YipConfig | ControllerConfig) -> None:
        """Take a :class:`YipConfig`, or the shared fields (ε, Λ, dt, Δθmax, solver) of a
        DD-PMI ``ControllerConfig`` (what the console's parameter panel sends)."""
        if not isinstance(config, YipConfig):
            step_max = config.step_max if config.step_max is not None else self._cfg.step_max
            config = dataclasses.replace(
                self._cfg, eps=config.eps, filter_lambda=config.filter_lambda,
                period_s=config.period_s, step_max=tuple(step_max),
                qp_backend=config.qp_backend,
            )  # fmt: skip
        if len(config.step_max) != self._n:
            raise ValueError(f"step_max has {len(config.step_max)} entries for {self._n} joints")
        self._set(config)
        for f in (self._theta_filter, self._points_filter):
            f.set_gain(config.filter_lambda, config.period_s)

    def set_goal(self, gamma_d: np.ndarray) -> None:
        """Set Γd, ``(N,)`` (finite)."""
        g = np.asarray(gamma_d, dtype=float)
        if g.shape != (self._N,) or not np.isfinite(g).all():
            raise ValueError(f"gamma_d must be finite with shape ({self._N},), got {g}")
        self._gamma_d = g.copy()
        self._stall.reset()

    def clear_goal(self) -> None:
        """Remove the goal."""
        self._gamma_d = None

    def set_joint_constraints(self, A: np.ndarray | None, b: np.ndarray | None) -> None:
        """A Δθ <= b (``(m, n)``, ``(m,)``); None clears."""
        if A is None or np.shape(A)[0] == 0:
            self._joint_ineq = None
            return
        A, b = np.atleast_2d(np.asarray(A, float)), np.atleast_1d(np.asarray(b, float))
        if A.shape[1] != self._n or b.shape != (A.shape[0],):
            raise ValueError(f"A must be (m, {self._n}) and b (m,), got {A.shape}, {b.shape}")
        self._joint_ineq = LinearInequality(A.copy(), b.copy())

    def set_feature_constraints(self, constraints: Iterable[FeatureConstraint]) -> None:
        """Feature-space constraints, linearised with Ĵ."""
        self._feature_constraints = tuple(constraints)

    def reset(self) -> None:
        """Forget Ĵ, the filters and counters; wiggle again at the next call with a goal."""
        cfg = self._cfg
        self._J = np.ones((self._N, self._n))
        self._theta_filter = LowPass(cfg.filter_lambda, cfg.period_s)
        self._points_filter = LowPass(cfg.filter_lambda, cfg.period_s)
        self._anchor: tuple[np.ndarray, np.ndarray] | None = None
        self._prober: Prober | None = None
        self._probe_pending = True
        self._stall.reset()
        self._k = self._failures = 0
        self._theta_f: np.ndarray | None = None
        self._gamma_f: np.ndarray | None = None
        self._error: np.ndarray | None = None
        self._ede = math.nan
        self._update: JacobianUpdate | None = None
        self._bounds: Bounds | None = None
        self._degenerate = False
        self._solve_time = 0.0
        self._out = StepOutput(np.zeros(self._n), "no_goal", "not started")

    # --- the step --------------------------------------------------------------------------
    def _emit(self, dtheta: np.ndarray, status: str, reason: str) -> StepOutput:
        self._out = StepOutput(dtheta, status, reason)
        return self._out

    def _learn(self, theta_f: np.ndarray, gamma_f: np.ndarray) -> None:
        """Gated Broyden update from the anchor; small motions keep accumulating."""
        self._update = None
        if self._anchor is None:
            self._anchor = (theta_f, gamma_f)
            return
        dth, dga = theta_f - self._anchor[0], gamma_f - self._anchor[1]
        if float(np.linalg.norm(dga)) < self._cfg.min_feature_motion:
            self._update = JacobianUpdate(self._J, False, "not_informative")
            return
        upd = broyden_update(
            self._J, dth, dga, self._cfg.alpha, gate=self._cfg.gate_fraction, step_scale=self._w
        )
        self._update = upd
        self._J = upd.J
        if upd.reason not in ("tiny_step", "not_informative"):
            self._anchor = (theta_f, gamma_f)

    def _probe(self, theta: np.ndarray, points: np.ndarray, bounds: Bounds) -> StepOutput | None:
        if self._prober is None:
            cfg = self._cfg
            self._prober = Prober(np.ones((self._N, self._n)), self._w,
                                  cfg.probe_settle_calls, cfg.probe_min_motion)  # fmt: skip
            self._probe_pending = False
            self._stall.reset()
        act = self._prober.step(theta, self._feature(points).gamma, bounds.lb, bounds.ub)
        self._anchor = None  # no Broyden update across wiggle moves
        if not act.done:
            return self._emit(np.clip(act.dtheta, bounds.lb, bounds.ub), "probing", act.reason)
        self._J = self._prober.jacobian
        self._prober = None
        return None

    def step(
        self,
        theta: np.ndarray,
        points: np.ndarray,
        *,
        valid: np.ndarray | None = None,
        theta_reference: np.ndarray | None = None,
    ) -> StepOutput:
        """One control period (same contract as :meth:`DDPMIController.step`)."""
        self._k += 1
        n = self._n
        theta = np.asarray(theta, dtype=float)
        points = np.asarray(points, dtype=float)
        if theta.shape != (n,) or points.shape != (self._M, 2):
            raise ValueError(f"theta must be ({n},) and points ({self._M}, 2)")
        ref = theta if theta_reference is None else np.asarray(theta_reference, dtype=float)
        self._update, self._solve_time = None, 0.0
        if valid is not None and not np.all(valid):
            self._anchor = None
            return self._emit(np.zeros(n), "hold_invalid", "tracker lost a feature")
        if not (np.isfinite(theta).all() and np.isfinite(ref).all() and np.isfinite(points).all()):
            self._anchor = None
            return self._emit(np.zeros(n), "hold_invalid", "non-finite joints or features")
        theta_f = self._theta_filter(theta)
        fv = self._feature(self._points_filter(points))
        self._theta_f, self._gamma_f, self._degenerate = theta_f, fv.gamma, fv.degenerate
        self._learn(theta_f, fv.gamma)
        bounds = step_bounds(ref, -self._w, self._w, self._limits)
        self._bounds = bounds
        if self._prober is not None and (out := self._probe(theta, points, bounds)) is not None:
            return out
        if self._gamma_d is None:
            self._error, self._ede, self._anchor = None, math.nan, None
            return self._emit(np.zeros(n), "no_goal", "no goal set")
        e = feature_error(fv.gamma, self._gamma_d)
        self._error, self._ede = e, ede_of(e)
        if self._ede <= self._cfg.eps:
            self._anchor = None
            self._stall.reset()
            return self._emit(np.zeros(n), "converged", f"EDE {self._ede:.3g} <= ε")
        stalled = self._cfg.stall_rewiggle and self._stall.update(self._ede)
        if self._probe_pending or stalled:
            if (out := self._probe(theta, points, bounds)) is not None:
                return out
        return self._solve(e, bounds)

    def _solve(self, e: np.ndarray, bounds: Bounds) -> StepOutput:
        cfg = self._cfg
        parts = [] if self._joint_ineq is None else [self._joint_ineq]
        assert self._gamma_f is not None  # filtered by step() before the solve
        parts += [c.inequality(self._gamma_f, self._J) for c in self._feature_constraints]
        ineq = stack(parts)
        G, h = (None, None) if ineq is None else ineq
        dx_d = task_step(e, cfg.kp, cfg.max_task_step)
        res = min_effort_step(self._J, dx_d, self._w, cfg.rho, bounds.lb, bounds.ub, G, h,
                              backend=cfg.qp_backend)  # fmt: skip
        self._solve_time = res.solve_time_s
        if res.status == "optimal":
            self._failures = 0
            return self._emit(res.dtheta, "ok", "")
        self._failures += 1
        fault = self._failures >= cfg.max_consecutive_solver_failures
        return self._emit(res.dtheta, "fault_solver" if fault else "solver_failed",
                          f"{res.status}: {res.reason}")  # fmt: skip

    # --- inspection ------------------------------------------------------------------------
    @property
    def jacobian(self) -> np.ndarray:
        """Ĵ, ``(N, n)`` (a copy)."""
        return self._J.copy()

    @property
    def state(self) -> ControllerState:
        """Snapshot after the last call (copies)."""

        def cp(x: np.ndarray | None) -> np.ndarray | None:
            return None if x is None else x.copy()

        upd = self._update
        return ControllerState(
            J=self._J.copy(), theta_f=cp(self._theta_f), gamma_f=cp(self._gamma_f),
            gamma_d=cp(self._gamma_d), error=cp(self._error), ede=self._ede, ymm=ymm(self._J),
            last_dtheta=self._out.dtheta.copy(),
            last_update=None if upd is None else upd._replace(J=upd.J.copy()),
            converged=self._out.status == "converged",
            probing=self._prober is not None or self._probe_pending, step_index=self._k,
            consecutive_solver_failures=self._failures,
            residual=math.nan if upd is None else upd.residual, status=self._out.status,
            reason=self._out.reason, feature_degenerate=self._degenerate,
            solve_time_s=self._solve_time,
            lb=None if self._bounds is None else self._bounds.lb.copy(),
            ub=None if self._bounds is None else self._bounds.ub.copy(),
        )  # fmt: skip
