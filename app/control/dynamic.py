r"""Moving targets: Piepmeier's dynamic Broyden update and a feed-forward DD-PMI step.

Piepmeier, McMurray & Lipkin, "Uncalibrated dynamic visual servoing", IEEE T-RA 20(1), 2004:
with a moving goal the error :math:`e(θ, t) = Γ(θ) − Γ_d(t)` depends on time as well, with a
known :math:`∂e/∂t = −\dot Γ_d`. Their update removes the target's share of the measured
error change before the secant correction,

.. math::

    Ĵ_{k+1} = Ĵ_k + β\,\frac{(Δe − \frac{∂e}{∂t}Δt − Ĵ_k Δθ)\,Δθ^T}{Δθ^T Δθ}

and their step aims where the target will be, :math:`e_k + \frac{∂e}{∂t}Δt` (feed-forward).
A static Broyden update on Δe instead learns the target's motion as if the robot made it.

DD-PMI learns from ΔΓ (the features' change), and :math:`Δe − \frac{∂e}{∂t}Δt = ΔΓ` when the
target displacement is known: :class:`DynamicDDPMIController` performs Piepmeier's update
with the exact displacement of the goal between the two update instants (so its Ĵ equals
the static controller's on the same data, to rounding; with ``estimator = "rls"`` that ΔΓ
goes to the RLS estimate as it is), and changes the *step*:

* feed-forward: the step's goal is :math:`Γ_d + \dot Γ_d\,(Δt + t_{lead})`, the target one
  period (plus the arm's lag) ahead;
* the step's error uses the newest (raw) features: the paper's low-pass delays Γ_f by
  (1 − α)/α ≈ 7 periods at Λ = 2 1/s, 15 Hz, which a moving goal turns into a lead or lag of
  7 periods' motion; Ĵ is still learned from the filtered Δθ, ΔΓ;
* no "converged" hold while the goal moves (it is never reached for good).

With no goal motion set, the controller is the static :class:`DDPMIController` exactly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.control.config import ControllerConfig
from app.control.controller import DDPMIController
from app.control.estimator import JacobianUpdate, broyden_update
from app.control.features import FeatureFunction, feature_error


def dynamic_broyden_update(
    J: np.ndarray,
    dtheta: np.ndarray,
    de: np.ndarray,
    de_dt_dt: np.ndarray,
    beta: float,
    **guards: float | np.ndarray | None,
) -> JacobianUpdate:
    r"""Piepmeier's dynamic Broyden update.

    .. math:: Ĵ ← Ĵ + β\,(Δe − \tfrac{∂e}{∂t}Δt − ĴΔθ)\,Δθ^T / (Δθ^TΔθ)

    Args:
        J: Ĵ ``(N, n)``.
        dtheta: Δθ ``(n,)`` joint units.
        de: measured change of the error Δe = e_k − e_{k−1} ``(N,)``.
        de_dt_dt: the target's share :math:`\frac{∂e}{∂t}Δt` ``(N,)`` (= −ΔΓ_d, the
            negated goal displacement over the interval).
        beta: β in [0, 1].
        **guards: keyword guards of :func:`app.control.estimator.broyden_update`.

    Returns:
        :class:`JacobianUpdate` (the static update with ΔΓ = Δe − ∂e/∂t Δt).
    """
    return broyden_update(J, dtheta, de - de_dt_dt, beta, **guards)  # type: ignore[arg-type]


@dataclasses.dataclass(frozen=True)
class DynamicConfig:
    """How :class:`DynamicDDPMIController` treats a moving goal."""

    feedforward: bool = True
    """Aim the step at Γd + Γ̇d (Δt + lead_s) (Piepmeier's feed-forward); False: at Γd."""
    raw_error: bool = True
    """Compute the step's error from the newest raw features (no filter lag); False: the
    filtered Γ_f, as the static controller."""
    lead_s: float = 1.0 / 15.0
    """Look-ahead beyond one period, s: the arm's lag between command and motion (the
    simulated arms reach a setpoint within about one 15 Hz period)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lead_s) and self.lead_s >= 0.0):
            raise ValueError(f"lead_s must be finite and >= 0 s, got {self.lead_s}")


class DynamicDDPMIController(DDPMIController):
    """DD-PMI with Piepmeier's dynamic update and feed-forward for a moving goal."""

    def __init__(
        self,
        config: ControllerConfig,
        feature: FeatureFunction,
        n_joints: int,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        weights: np.ndarray | None = None,
        dynamic: DynamicConfig | None = None,
        coupling: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Args: as :class:`DDPMIController`, plus ``dynamic`` (None: the defaults)."""
        self.dynamic = dynamic or DynamicConfig()
        self._rate: np.ndarray | None = None
        self._goal_at_anchor: np.ndarray | None = None
        super().__init__(config, feature, n_joints, limits, weights=weights, coupling=coupling)

    # --- the moving goal ----------------------------------------------------------------
    def set_goal_motion(self, gamma_d: np.ndarray, gamma_d_rate: np.ndarray | None) -> None:
        """Set Γd(t) ``(N,)`` and its rate Γ̇d ``(N,)`` in Γ units per s (None: static)."""
        self.set_goal(gamma_d)
        if gamma_d_rate is None:
            self._rate = None
            return
        rate = np.asarray(gamma_d_rate, dtype=float)
        if rate.shape != (self._N,) or not np.isfinite(rate).all():
            raise ValueError(f"gamma_d_rate must be finite with shape ({self._N},), got {rate}")
        self._rate = rate.copy()

    def clear_motion(self) -> None:
        """The goal stands still from now on (the static controller again)."""
        self._rate = None

    @property
    def moving(self) -> bool:
        """A goal rate is set."""
        return self._rate is not None

    # --- hooks of DDPMIController -----------------------------------------------------------
    def _learn(self, theta_f: np.ndarray, gamma_f: np.ndarray) -> None:
        anchor = self._anchor
        super()._learn(theta_f, gamma_f)
        if self._anchor is not anchor:  # a new anchor: remember the goal at that instant
            self._goal_at_anchor = None if self._gamma_d is None else self._gamma_d.copy()

    def _update_jacobian(self, dtheta: np.ndarray, dgamma: np.ndarray) -> JacobianUpdate:
        g0, g1 = self._goal_at_anchor, self._gamma_d
        if g0 is None or g1 is None or np.array_equal(g0, g1) or self._cfg.estimator == "rls":
            # Piepmeier's Δe − ∂e/∂t·Δt is the measured ΔΓ: RLS learns from ΔΓ as it is
            return super()._update_jacobian(dtheta, dgamma)
        # Δe and ∂e/∂t·Δt of Piepmeier's update, from the measured ΔΓ_f and the known goal
        de_dt_dt = -(g1 - g0)
        de = dgamma + de_dt_dt
        cfg = self._cfg
        return dynamic_broyden_update(
            self._J,
            dtheta,
            de,
            de_dt_dt,
            cfg.beta,
            min_step=cfg.min_update_step,
            gate=cfg.gate_fraction,
            step_scale=self._gate_scale,
            reject_ratio=cfg.reject_ratio,
        )

    def _converged_now(self) -> bool:
        return self._rate is None and super()._converged_now()

    def _step_error(self, e: np.ndarray, points: np.ndarray) -> np.ndarray:
        if self._rate is None or self._gamma_d is None:
            return e
        dyn = self.dynamic
        goal = self._gamma_d
        if dyn.feedforward:
            goal = goal + self._rate * (self._cfg.period_s + dyn.lead_s)
        gamma = self._feature(points).gamma if dyn.raw_error else self._gamma_f
        assert gamma is not None  # filtered before the step
        return feature_error(gamma, goal)
