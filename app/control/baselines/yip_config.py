"""Parameters of the Yip & Camarillo (2014) model-less controller, as benchmarked here."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from app.control.config import ControllerConfig, QPBackend


@dataclasses.dataclass(frozen=True)
class YipConfig:
    """Every parameter of :class:`~app.control.baselines.yip2014.YipCamarilloController`."""

    step_max: tuple[float, ...]
    """Per-joint bound Δθmax of one step, joint units (rad or m); also the effort weights W."""
    kp: float = 0.5
    """Proportional gain K_p of the task step Δx_d = −K_p e (dimensionless)."""
    max_task_step: float = 15.0
    """Saturation s_max of ‖Δx_d‖, Γ units (px for the overlay)."""
    rho: float = 1e4
    """Weight ρ of the task equality ĴΔθ = Δx_d, turned into a penalty (near hard)."""
    alpha: float = 0.5
    """Broyden rate α in (0, 1] (Yip & Camarillo: 0.5)."""
    eps: float = 1.0
    """Convergence threshold ε on EDE, Γ units (px)."""
    filter_lambda: float = 2.0
    """Low-pass rate Λ on joints and points, 1/s (as DD-PMI, for a like comparison)."""
    period_s: float = 1.0 / 15.0
    """Control period, s."""
    gate_fraction: float = 0.05
    """Actuator motion gate: no update while ‖Δθ/Δθmax‖ is below this (motion accumulates)."""
    min_feature_motion: float = 0.5
    """Tip motion gate: no update while ‖ΔΓ‖ is below this, Γ units (motion accumulates)."""
    probe_settle_calls: int = 2
    """Zero-motion calls after each wiggle move before it is measured."""
    probe_min_motion: float = 0.2
    """A wiggled joint that moved less than this fraction of its δ keeps the prior column."""
    stall_rewiggle: bool = False
    """Re-initialise Ĵ by wiggling when EDE stalls (the remedy of a known failure mode;
    off in the faithful baseline)."""
    stall_window: int = 15
    """Steps over which EDE must improve (stall re-wiggle)."""
    stall_improvement: float = 0.01
    """Relative EDE improvement required over the window."""
    qp_backend: QPBackend = "daqp"
    """QP solver (Yip & Camarillo used a generated real-time convex solver)."""
    max_consecutive_solver_failures: int = 5
    """Failed solves in a row before ``fault_solver``."""

    def __post_init__(self) -> None:
        if not self.step_max or not all(math.isfinite(x) and x > 0 for x in self.step_max):
            raise ValueError(f"step_max entries must be finite and > 0, got {self.step_max}")
        for name in ("kp", "max_task_step", "rho", "filter_lambda", "period_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if not (math.isfinite(self.eps) and self.eps >= 0):
            raise ValueError(f"eps must be finite and >= 0, got {self.eps}")
        if not 0.0 <= self.gate_fraction < 1.0 or self.min_feature_motion < 0:
            raise ValueError("gate_fraction must be in [0, 1) and min_feature_motion >= 0")
        if self.stall_window < 2 or not 0 < self.stall_improvement < 1:
            raise ValueError("stall_window >= 2 and stall_improvement in (0, 1) required")
        if self.max_consecutive_solver_failures < 1:
            raise ValueError("max_consecutive_solver_failures must be >= 1")


def yip_config_from(cfg: ControllerConfig, **overrides: Any) -> YipConfig:
    """A :class:`YipConfig` sharing ε, Λ, dt, Δθmax and the solver of a DD-PMI config.

    Raises:
        ValueError: when ``cfg.step_max`` is None (Yip's effort weights need it).
    """
    if cfg.step_max is None:
        raise ValueError("yip2014 needs a step bound (ControllerConfig.step_max)")
    base = {
        "step_max": tuple(cfg.step_max),
        "eps": cfg.eps,
        "filter_lambda": cfg.filter_lambda,
        "period_s": cfg.period_s,
        "qp_backend": cfg.qp_backend,
        "max_consecutive_solver_failures": cfg.max_consecutive_solver_failures,
    }
    return YipConfig(**{**base, **overrides})
