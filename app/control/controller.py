"""The DD-PMI controller (paper, Algorithm 1): filter → Broyden update → constrained step.

One :meth:`DDPMIController.step` per control period:

1. θ and the feature points pass through the same low-pass filter (Λ, dt); Γ_f = Γ(v_f).
2. Broyden update of Ĵ with Δθ_f, ΔΓ_f since the last update (before solving).
3. e = Γ_f − Γd; EDE <= ε → ``converged`` and a zero step (filtering continues, control
   resumes when the error grows; no learning while holding, as the paper's loop stops).
4. Δθ = argmin ‖ĴΔθ + e‖² within the step box ∩ joint limits around ``theta_reference``
   and the joint-space / feature-space inequalities (the latter linearised at the latest
   raw features, since the filtered ones lag).

Optional per-component weights W = diag(w) make the step a weighted least-squares problem,
Δθ = argmin ‖W(ĴΔθ + e)‖², and the EDE ‖W e‖ (for stacked goals whose components have
different units, :mod:`app.control.shape_features`); Ĵ is learned unweighted (the Broyden
update commutes with a constant row scaling). Points may be 2-D (px) or 3-D (a sensor's
positions, the feature's ``point_dim``).

Invalid input (NaN, missing features, ``valid`` false) holds with a zero step, touches
neither the filters nor Ĵ, and makes the next valid call re-base ΔΓ instead of producing a
jump update. Same inputs give bit-identical outputs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from app.control.config import ControllerConfig
from app.control.constraints import (
    Bounds,
    FeatureConstraint,
    LinearInequality,
    check_coupling,
    coupling_rows,
    stack,
    step_bounds,
)
from app.control.estimator import (
    ACCUMULATE_REASONS,
    JacobianUpdate,
    broyden_update,
    initial_jacobian,
)
from app.control.excitation import excite
from app.control.features import FeatureFunction, feature_error
from app.control.filters import LowPass
from app.control.limit_margin import at_limit, limit_margin_rows
from app.control.metrics import ede as ede_of
from app.control.metrics import ymm
from app.control.play import TakeUpBrake, take_up_play
from app.control.probing import Prober, StallMonitor
from app.control.protocol import STATUSES, Controller, ControllerState, StepOutput
from app.control.rls import rls_update
from app.control.step import StepResult, solve_validated

__all__ = ["STATUSES", "Controller", "ControllerState", "DDPMIController", "StepOutput"]


def _vector(x: ArrayLike, n: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},), got {a.shape}")
    return a


def _finite(x: np.ndarray) -> bool:
    """All entries of a 1-D array finite (one dot product; |x| > 1e154 also counts as not)."""
    return math.isfinite(np.dot(x, x))


class DDPMIController:
    """The paper's data-driven, priori-model-independent controller (implements Controller)."""

    def __init__(
        self,
        config: ControllerConfig,
        feature: FeatureFunction,
        n_joints: int,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        weights: np.ndarray | None = None,
        coupling: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Args:
        config: the parameters (see :class:`ControllerConfig`).
        feature: Γ(v) (e.g. ``Overlay()``, ``RadiusOfCurvature()``).
        n_joints: n, the number of controlled inputs.
        limits: absolute joint limits ``(lower, upper)``, each ``(n,)`` joint units, or None.
        weights: per-component weights w ``(N,)`` (finite, > 0) of the weighted step and
            EDE ‖diag(w) e‖; None: unweighted (the paper).
        coupling: the arm's absolute input coupling ``(A (m, n), b (m,))``, ``A θ <= b``
            (an actuator fact, :class:`app.interfaces.arm.JointLimits`), or None.

        Raises:
            ValueError: on inconsistent sizes or limits.
        """
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        self._feature = feature
        self._n, self._N, self._M = int(n_joints), int(feature.dim), int(feature.num_points)
        self._D = int(getattr(feature, "point_dim", 2))
        self._w: np.ndarray | None = None
        self.set_weights(weights)
        self._limits: tuple[np.ndarray, np.ndarray] | None = None
        if limits is not None:
            lo, hi = (_vector(x, self._n, "joint limit") for x in limits)
            if not (lo <= hi).all() or np.isnan(lo).any() or np.isnan(hi).any():
                raise ValueError(f"joint limits need lower <= upper, got {lo} and {hi}")
            self._limits = (lo, hi)
        self._coupling = check_coupling(coupling, self._n)
        self._ref = np.zeros(self._n)
        self._joint_ineq: LinearInequality | None = None
        self._feature_constraints: tuple[FeatureConstraint, ...] = ()
        self._gamma_d: np.ndarray | None = None
        self._cfg = config
        self._apply_config(config)
        self._J = initial_jacobian(config.j0, self._N, self._n)
        self._P = np.eye(self._n)
        self._excite_sign = 1.0  # alternates between excited steps (app/control/excitation.py)
        self.reset()

    # --- configuration -------------------------------------------------------------------
    def _apply_config(self, cfg: ControllerConfig) -> None:
        n = self._n
        for name in ("step_max", "step_min"):
            v = getattr(cfg, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name} has {len(v)} entries for {n} joints")
        if cfg.j0.probe_delta is not None and len(cfg.j0.probe_delta) != n:
            raise ValueError(f"j0.probe_delta has {len(cfg.j0.probe_delta)} entries for {n} joints")
        if cfg.j0.mode == "matrix":
            initial_jacobian(cfg.j0, self._N, n)  # raises on a wrong shape
        self._step_ub = np.full(n, np.inf) if cfg.step_max is None else np.array(cfg.step_max)
        if cfg.step_min is not None:
            self._step_lb = np.array(cfg.step_min, dtype=float)
        else:
            self._step_lb = -self._step_ub
        d = cfg.j0.probe_delta if cfg.j0.probe_delta is not None else cfg.step_max
        self._probe_deltas = None if d is None else np.array(d, dtype=float)
        self._gate_scale = None if cfg.step_max is None else np.array(cfg.step_max, dtype=float)
        if cfg.backlash is not None and len(cfg.backlash) != n:
            raise ValueError(f"backlash has {len(cfg.backlash)} entries for {n} joints")
        self._backlash = None if not cfg.backlash else np.array(cfg.backlash, dtype=float)
        self._stall = StallMonitor(cfg.stall_window, cfg.stall_improvement, cfg.stall_noise_ratio)
        self._cfg = cfg

    def set_config(self, config: ControllerConfig) -> None:
        """Change parameters mid-run: filters keep their state, Ĵ is kept unless ``j0`` changed
        (then Ĵ is re-initialised, and a probe is requested for mode ``probe``)."""
        old = self._cfg
        self._apply_config(config)
        self._theta_filter.set_gain(config.filter_lambda, config.period_s)
        self._points_filter.set_gain(config.filter_lambda, config.period_s)
        self._play_filter.set_gain(config.filter_lambda, config.period_s)
        if config.j0 != old.j0:
            self._J = initial_jacobian(config.j0, self._N, self._n)
            self._probe_pending = config.j0.mode == "probe"
            self._rebase = True

    @property
    def config(self) -> ControllerConfig:
        """The current configuration."""
        return self._cfg

    def set_goal(self, gamma_d: np.ndarray) -> None:
        """Set Γd, ``(N,)`` (finite). Ĵ is kept; convergence and stall history restart."""
        g = _vector(gamma_d, self._N, "gamma_d")
        if not np.isfinite(g).all():
            raise ValueError(f"gamma_d must be finite, got {g}")
        self._gamma_d = g.copy()
        self._stall.reset()
        self._margin_armed = False
        self._brake.reset()

    def set_weights(self, weights: np.ndarray | None) -> None:
        """Per-component weights w ``(N,)`` (finite, > 0) of the step and the EDE; None: none."""
        if weights is None:
            self._w = None
            return
        w = _vector(weights, self._N, "weights")
        if not (np.isfinite(w).all() and (w > 0.0).all()):
            raise ValueError(f"weights must be finite and > 0, got {w}")
        self._w = w.copy()

    @property
    def weights(self) -> np.ndarray | None:
        """The per-component weights ``(N,)`` (a copy), or None."""
        return None if self._w is None else self._w.copy()

    def clear_goal(self) -> None:
        """Remove the goal: ``step`` then returns ``no_goal`` (and keeps filtering)."""
        self._gamma_d = None

    def set_joint_constraints(self, A: np.ndarray | None, b: np.ndarray | None) -> None:
        """The paper's A Δθ <= b (``(m, n)``, ``(m,)``); None or zero rows clear them."""
        if A is None or np.shape(A)[0] == 0:
            self._joint_ineq = None
            return
        A, b = np.atleast_2d(np.asarray(A, float)), np.atleast_1d(np.asarray(b, float))
        if A.shape[1] != self._n or b.shape != (A.shape[0],):
            raise ValueError(f"A must be (m, {self._n}) and b (m,), got {A.shape}, {b.shape}")
        if not np.isfinite(A).all() or np.isnan(b).any():
            raise ValueError("A must be finite and b must not contain NaN")
        self._joint_ineq = LinearInequality(A.copy(), b.copy())

    def set_feature_constraints(self, constraints: Iterable[FeatureConstraint]) -> None:
        """Replace the feature-space constraints (e.g. ``LinearFeatureConstraint(C, d)``,
        ``KeepInRect``, ``NoGoRect``); an empty iterable clears them."""
        cs = tuple(constraints)
        for c in cs:
            if not isinstance(c, FeatureConstraint):
                raise TypeError(f"{c!r} has no inequality(gamma, J) method")
        self._feature_constraints = cs

    def set_jacobian(self, J: np.ndarray) -> None:
        """Overwrite Ĵ (``(N, n)``, finite), e.g. with a true Jacobian for an oracle.
        Cancels a pending (not a running) probe."""
        J = np.asarray(J, dtype=float)
        if J.shape != (self._N, self._n) or not np.isfinite(J).all():
            raise ValueError(f"J must be finite with shape {(self._N, self._n)}, got {J.shape}")
        self._J = J.copy()
        self._P = np.eye(self._n)
        self._probe_pending = False

    def rebase(self) -> None:
        """Start ΔΓ afresh at the next valid call (no Broyden update across a gap, e.g. a
        pause or teleop moves); filters and Ĵ are kept."""
        self._rebase = True
        self._stall.reset()

    def start_probe(self) -> None:
        """Probe Ĵ again, starting at the next call that has valid input and a goal."""
        self._probe_pending = True

    def reset(self) -> None:
        """Forget Ĵ, the filters, counters and any probe; keep goal, constraints, config."""
        cfg = self._cfg
        self._J = initial_jacobian(cfg.j0, self._N, self._n)
        self._P = np.eye(self._n)
        self._theta_filter = LowPass(cfg.filter_lambda, cfg.period_s)
        self._points_filter = LowPass(cfg.filter_lambda, cfg.period_s)
        self._anchor: tuple[np.ndarray, np.ndarray] | None = None
        self._play: np.ndarray | None = None
        self._play_filter = LowPass(cfg.filter_lambda, cfg.period_s)
        self._rebase = True
        self._prober: Prober | None = None
        self._probe_pending = cfg.j0.mode == "probe"
        self._stall.reset()
        self._margin_armed = False  # the stall-armed limit margin (limit_margin_on_stall)
        self._brake = TakeUpBrake(self._n, cfg.backlash_chatter_steps)
        self._k = 0
        self._failures = 0
        self._theta_f: np.ndarray | None = None
        self._gamma_f: np.ndarray | None = None
        self._error: np.ndarray | None = None
        self._ede = self._ede_ahead = math.nan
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
        """Broyden update from the anchor (the state at the last update) to now."""
        self._update = None
        if self._anchor is None or self._rebase:
            self._anchor, self._rebase = (theta_f, gamma_f), False
            return
        upd = self._update_jacobian(theta_f - self._anchor[0], gamma_f - self._anchor[1])
        self._update = upd
        self._J = upd.J
        if upd.reason not in ACCUMULATE_REASONS:  # small motion keeps accumulating
            self._anchor = (theta_f, gamma_f)

    def _update_jacobian(self, dtheta: np.ndarray, dgamma: np.ndarray) -> JacobianUpdate:
        """The guarded update (Broyden or RLS) with Δθ_f, ΔΓ_f since the anchor (a subclass
        hook)."""
        cfg = self._cfg
        if cfg.estimator == "rls":
            assert self._gate_scale is not None  # the config requires step_max
            upd, self._P = rls_update(
                self._J,
                self._P,
                dtheta,
                dgamma,
                self._gate_scale,
                cfg.rls_forgetting,
                min_step=cfg.min_update_step,
            )
            return upd
        return broyden_update(
            self._J,
            dtheta,
            dgamma,
            cfg.beta,
            min_step=cfg.min_update_step,
            gate=cfg.gate_fraction,
            step_scale=self._gate_scale,
            reject_ratio=cfg.reject_ratio,
        )

    def _through_play(self, theta: np.ndarray, keep: bool = True) -> np.ndarray:
        """The input after the drive's play (``backlash``): y = clip(y, θ − w/2, θ + w/2);
        ``keep=False`` evaluates it for a reference without moving the play state."""
        w = self._backlash
        if w is None:
            return theta
        y = theta.copy() if self._play is None else self._play
        y = np.asarray(np.clip(y, theta - w / 2, theta + w / 2), dtype=float)
        if keep:
            self._play = y
        return y

    def _converged_now(self) -> bool:
        """EDE <= ε, and so is the lag-compensated EDE when that is on (a subclass hook: a
        moving goal is never reached for good)."""
        return max(self._ede, self._ede_ahead) <= self._cfg.eps

    def _step_error(self, e: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The error the step minimises (a subclass hook): the filtered e."""
        return e

    def _probe(self, theta: np.ndarray, points: np.ndarray, bounds: Bounds) -> StepOutput | None:
        """Run (or start) the probing sequence; None once it is done (control continues)."""
        if self._prober is None:
            # columns that cannot be probed keep the current Ĵ (scale·ones before the first)
            cfg = self._cfg.j0
            assert self._probe_deltas is not None  # the config requires a probing move size
            self._prober = Prober(
                self._J,
                self._probe_deltas,
                cfg.probe_settle_calls,
                cfg.probe_min_motion,
                return_moves=cfg.probe_return,
                move_calls=cfg.probe_move_calls,
            )
            self._probe_pending = False
            self._stall.reset()
        act = self._prober.step(theta, self._feature(points).gamma, bounds.lb, bounds.ub)
        self._rebase = True  # no Broyden update across probing moves
        if not act.done:
            dtheta = np.minimum(np.maximum(act.dtheta, bounds.lb), bounds.ub)
            return self._emit(dtheta, "probing", act.reason)
        self._J = self._prober.jacobian
        self._P = np.eye(self._n)  # a fresh measurement: forget the old secants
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
        """One control period.

        Args:
            theta: measured inputs θ, ``(n,)`` joint units.
            points: feature points, ``(M, D)`` (px, or mm for a 3-D sensor; NaN rows for
                lost features).
            valid: ``(M,)`` bool, False for features the tracker lost (None: all valid).
            theta_reference: what Δθ is added to (the arm's latest setpoint), ``(n,)``;
                None: ``theta``. Joint limits bound ``theta_reference + Δθ``.

        Returns:
            :class:`StepOutput`; Δθ is zero for every status but ``ok`` and ``probing``.

        Raises:
            ValueError: on wrongly shaped arrays (a programming error, not bad data).
        """
        self._k += 1
        n = self._n
        theta = _vector(theta, n, "theta")
        points = np.asarray(points, dtype=float)
        if points.shape != (self._M, self._D):
            raise ValueError(f"points must have shape ({self._M}, {self._D}), got {points.shape}")
        ref = theta if theta_reference is None else _vector(theta_reference, n, "theta_reference")
        self._update, self._solve_time = None, 0.0
        if valid is not None and not np.all(valid):
            self._rebase = True
            return self._emit(np.zeros(n), "hold_invalid", "tracker lost a feature")
        if not (_finite(theta) and (ref is theta or _finite(ref)) and _finite(points.ravel())):
            self._rebase = True
            return self._emit(np.zeros(n), "hold_invalid", "non-finite joints or features")
        theta_f = self._theta_filter(theta)
        fv = self._feature(self._points_filter(points))
        gamma_f = fv.gamma
        self._theta_f, self._gamma_f, self._degenerate = theta_f, gamma_f, fv.degenerate
        # the input after the drive's play, filtered alike (θ_f itself without play)
        theta_e = (
            theta_f if self._backlash is None else self._play_filter(self._through_play(theta))
        )
        self._learn(theta_e, gamma_f)
        bounds = step_bounds(ref, self._step_lb, self._step_ub, self._limits)
        self._bounds, self._ref = bounds, ref
        if self._prober is not None and (out := self._probe(theta, points, bounds)) is not None:
            return out
        if self._gamma_d is None:
            self._error, self._ede, self._rebase = None, math.nan, True
            return self._emit(np.zeros(n), "no_goal", "no goal set")
        e = feature_error(gamma_f, self._gamma_d)
        self._error, self._ede = e, ede_of(e if self._w is None else self._w * e)
        self._ede_ahead = self._ede
        if self._cfg.lag_compensation:  # the error where the reference is taking the robot
            e = e + self._J @ (self._through_play(ref, keep=False) - theta_e)
            self._ede_ahead = ede_of(e if self._w is None else self._w * e)
        if self._converged_now():
            self._rebase = True
            self._stall.reset()
            return self._emit(np.zeros(n), "converged", f"EDE {self._ede:.3g} <= ε")
        stalled = (
            not self._probe_pending and self._cfg.stall_reprobe and self._stall.update(self._ede)
        )
        if stalled and not self._margin_armed and self._cfg.limit_margin_on_stall > 0.0:
            self._margin_armed = self._limits is not None and bool(
                at_limit(self._ref, self._limits, self._step_lb, self._step_ub).any()
            )
        if self._probe_pending or stalled:
            if (out := self._probe(theta, points, bounds)) is not None:
                return out
        return self._solve(self._step_error(e, points), bounds, points)

    def _take_up(self, dy: np.ndarray) -> np.ndarray:
        """The command that moves the robot by the QP's step ``dy``: it first crosses the
        drive's declared play where the step reverses an input (:mod:`app.control.play`)."""
        assert self._backlash is not None and self._gate_scale is not None
        rows = stack(self._joint_rows())
        dtheta = take_up_play(
            dy,
            play=self._through_play(self._ref, keep=False),
            theta_ref=self._ref,
            width=self._backlash,
            fraction=self._brake.fractions(self._cfg.backlash_takeup),
            step_scale=self._gate_scale,
            min_fraction=self._cfg.backlash_takeup_min,
            limits=self._limits,
            G=None if rows is None else rows.G,
            h=None if rows is None else rows.h,
        )
        near = self._ede < np.linalg.norm(self._J, axis=0) * self._backlash  # EDE in Γ units
        self._brake.record(self._k, dtheta - dy, near)
        return dtheta

    def _joint_rows(self) -> list[LinearInequality]:
        """The joint-space rows of this step: the paper's A Δθ <= b and the arm's coupling."""
        parts = [] if self._joint_ineq is None else [self._joint_ineq]
        if self._coupling is not None:
            parts.append(coupling_rows(*self._coupling, self._ref))
        return parts

    def _inequalities(self, points: np.ndarray) -> LinearInequality | None:
        """The rows ``G Δθ <= h`` of this step: the joint-space rows and the feature
        constraints."""
        parts = self._joint_rows()
        if self._feature_constraints:
            # linearise at the latest raw features, not the filtered ones: Γ_f lags by
            # ~1/Λ (0.5 s in the paper), and a keep-out region must hold for the real robot
            gamma_now = self._feature(points).gamma
            parts += [c.inequality(gamma_now, self._J) for c in self._feature_constraints]
        return stack(parts)

    def _solve_step(
        self, e: np.ndarray, bounds: Bounds, G: np.ndarray | None, h: np.ndarray | None
    ) -> StepResult:
        """The step law (a subclass hook): DD-PMI's constrained least squares."""
        cfg = self._cfg
        J = self._J
        if self._w is not None:  # weighted LS: min ‖W(ĴΔθ + e)‖²
            J, e = self._w[:, None] * J, self._w * e
        armed = self._margin_armed  # only ever set with limit_margin_on_stall > 0
        margin = max(cfg.limit_margin, cfg.limit_margin_on_stall if armed else 0.0)
        weight = cfg.limit_weight
        if cfg.limit_weight_error_cap and not armed:  # μ_k = min(μ, ‖e‖²)
            weight = min(weight, float(e @ e))
        if margin > 0.0 and self._limits is not None:
            rows = limit_margin_rows(self._ref, self._limits, margin, weight)
            if rows is not None:  # a redundant input near its limit (app/control/limit_margin.py)
                J, e = np.vstack([J, rows[0]]), np.concatenate([e, rows[1]])
        # the inputs are well formed here (finite Ĵ, e, G; lb <= 0 <= ub): skip re-validation
        return solve_validated(J, e, bounds.lb, bounds.ub, G, h, cfg.qp_backend, cfg.damping)

    def _solve(self, e: np.ndarray, bounds: Bounds, points: np.ndarray) -> StepOutput:
        ineq = self._inequalities(points)
        G, h = (None, None) if ineq is None else ineq
        res = self._solve_step(e, bounds, G, h)
        self._solve_time = res.solve_time_s
        if res.status == "optimal":
            self._failures = 0
            dtheta = res.dtheta
            if self._cfg.estimator == "rls" and self._gate_scale is not None:
                dtheta, used = excite(
                    dtheta,
                    P=self._P,
                    scale=self._gate_scale,
                    lb=bounds.lb,
                    ub=bounds.ub,
                    G=G,
                    h=h,
                    fraction=self._cfg.excitation,
                    ratio=self._cfg.excitation_ratio,
                    sign=self._excite_sign,
                )
                self._excite_sign = -used if used else self._excite_sign
            if self._backlash is not None and self._cfg.backlash_takeup > 0.0:
                dtheta = self._take_up(dtheta)
            return self._emit(dtheta, "ok", "")
        self._failures += 1
        status = (
            "fault_solver"
            if self._failures >= self._cfg.max_consecutive_solver_failures
            else "solver_failed"
        )
        return self._emit(res.dtheta, status, f"{res.status}: {res.reason}")

    # --- inspection ------------------------------------------------------------------------
    @property
    def jacobian(self) -> np.ndarray:
        """Ĵ, ``(N, n)`` (a copy)."""
        return self._J.copy()

    @property
    def state(self) -> ControllerState:
        """Snapshot after the last call (copies; computing it costs a few µs)."""

        def cp(x: np.ndarray | None) -> np.ndarray | None:
            return None if x is None else x.copy()

        upd = self._update
        return ControllerState(
            J=self._J.copy(),
            theta_f=cp(self._theta_f),
            gamma_f=cp(self._gamma_f),
            gamma_d=cp(self._gamma_d),
            error=cp(self._error),
            ede=self._ede,
            ymm=ymm(self._J),
            last_dtheta=self._out.dtheta.copy(),
            last_update=None if upd is None else upd._replace(J=upd.J.copy()),
            converged=self._out.status == "converged",
            probing=self._prober is not None or self._probe_pending,
            step_index=self._k,
            consecutive_solver_failures=self._failures,
            residual=math.nan if upd is None else upd.residual,
            status=self._out.status,
            reason=self._out.reason,
            feature_degenerate=self._degenerate,
            solve_time_s=self._solve_time,
            lb=None if self._bounds is None else self._bounds.lb.copy(),
            ub=None if self._bounds is None else self._bounds.ub.copy(),
        )
