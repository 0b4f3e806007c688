"""Controller configuration: frozen dataclasses (tyro turns the field docstrings into --help).

:func:`paper_config` is the paper's exact setting (Alambeigi et al., "Method" and the free-space
experiments): Ĵ(0) all ones, β = 0.7, Λ = diag(2, ...), ε = 1 px, 15 Hz, no extra guards.
:func:`robust_config` adds what improved the algorithm on our synthetic plants
(docs/design/control.md and tests/control): probing initialisation and stall re-probe.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

J0Mode = Literal["ones", "scaled", "identity", "matrix", "probe"]
QPBackend = Literal["daqp", "piqp"]
Estimator = Literal["broyden", "rls"]


@dataclasses.dataclass(frozen=True)
class J0Config:
    """How the estimated Jacobian Ĵ(0) is initialised."""

    mode: J0Mode = "ones"
    """``ones``: all ones (the paper); ``scaled``: the same (use ``scale``); ``identity``:
    eye(N, n); ``matrix``: ``matrix``; ``probe``: n small one-joint moves measure Ĵ(0)
    column by column before control starts."""
    scale: float = 1.0
    """Factor on Ĵ(0) for every mode (x10, x100 ... as in the paper's Fig. 16); for ``probe``
    it scales the prior kept for columns that cannot be probed. px per joint unit."""
    matrix: tuple[tuple[float, ...], ...] | None = None
    """Ĵ(0) for mode ``matrix``: N rows of n entries, px per joint unit (rad or m)."""
    probe_delta: tuple[float, ...] | None = None
    """|δ_i| of each probing move, joint units (rad or m); None: the step bound Δθmax."""
    probe_settle_calls: int = 1
    """Zero-motion controller calls between a probing move and its measurement (lets the
    robot and camera catch up; raise it when the robot lags more than one period)."""
    probe_min_motion: float = 0.2
    """A probed joint that moved less than this fraction of its δ keeps the prior column."""
    probe_return: bool = True
    """Move each probed joint back before the next (its column fits both differences);
    False: leave it displaced by δ and measure the forward difference only (half the calls)."""
    probe_move_calls: int = 1
    """Calls each probing move (and return) lasts, δ each: a move of this many δ, for a
    feature signal above the pixel noise where one step bound moves it less."""

    def __post_init__(self) -> None:
        if self.mode not in ("ones", "scaled", "identity", "matrix", "probe"):
            raise ValueError(
                f"J0 mode must be ones/scaled/identity/matrix/probe, got {self.mode!r}"
            )
        if not (math.isfinite(self.scale) and self.scale != 0.0):
            raise ValueError(f"J0 scale must be finite and non-zero, got {self.scale}")
        if self.mode == "matrix":
            if not self.matrix or len({len(r) for r in self.matrix}) != 1:
                raise ValueError("J0 mode 'matrix' needs `matrix`: N rows of equal length n")
            if not all(math.isfinite(x) for r in self.matrix for x in r):
                raise ValueError("J0 matrix has non-finite entries")
        if self.probe_delta is not None and not all(
            math.isfinite(d) and d > 0.0 for d in self.probe_delta
        ):
            raise ValueError(f"probe_delta entries must be finite and > 0, got {self.probe_delta}")
        if self.probe_settle_calls < 0:
            raise ValueError(f"probe_settle_calls must be >= 0, got {self.probe_settle_calls}")
        if self.probe_move_calls < 1:
            raise ValueError(f"probe_move_calls must be >= 1, got {self.probe_move_calls}")
        if not 0.0 <= self.probe_min_motion < 1.0:
            raise ValueError(f"probe_min_motion must be in [0, 1), got {self.probe_min_motion}")


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Every parameter of the DD-PMI controller (defaults: the paper's values, no step bound)."""

    beta: float = 0.7
    """Broyden rate β in [0, 1] (paper: 0.7)."""
    j0: J0Config = dataclasses.field(default_factory=J0Config)
    """Initialisation of Ĵ."""
    eps: float = 1.0
    """Convergence threshold ε on EDE = ‖Γ − Γd‖, in Γ's unit (px for overlay; paper: 1 px)."""
    filter_lambda: float = 2.0
    """Low-pass rate Λ, 1/s, applied alike to joints and features (paper: diag(2, ...)).
    ``inf`` disables filtering."""
    period_s: float = 1.0 / 15.0
    """Control period dt, s (paper: 15 Hz); sets the discrete filter gain 1 − exp(−Λ dt)."""
    step_max: tuple[float, ...] | None = None
    """Per-joint upper bound Δθmax of one step, joint units (rad or m); None: unbounded."""
    step_min: tuple[float, ...] | None = None
    """Per-joint lower bound Δθmin (each <= 0), joint units; None: −Δθmax."""
    qp_backend: QPBackend = "daqp"
    """QP solver: ``daqp`` (called directly, verified against qpsolvers.solve_ls) or ``piqp``
    (through qpsolvers.solve_ls). daqp is exact and fastest (``ddpmi bench step``)."""
    damping: float = 0.0
    """Tikhonov weight λ >= 0 on ‖Δθ‖² (px² per joint unit²); makes the step unique when
    N < n (0: the paper; DAQP's proximal iterations then pick one minimiser)."""
    min_update_step: float = 1e-12
    """No Broyden update while ‖Δθ‖ (filtered, since the last update) is below this, joint
    units; the motion accumulates until it is large enough."""
    gate_fraction: float = 0.0
    """Informativeness gate: no update while ‖Δθ / Δθmax‖ < this (motion accumulates).
    0 = the paper (update every step). Needs ``step_max``."""
    reject_ratio: float = 0.0
    """Reject an update when ‖ΔΓ‖ > ratio·‖Ĵ‖₂‖Δθ‖ (something else moved the robot).
    0 = off (the paper)."""
    stall_reprobe: bool = False
    """Probe Ĵ again when EDE stalls (see ``stall_window`` / ``stall_improvement``)."""
    stall_window: int = 15
    """K: control steps over which EDE must improve (stall re-probe)."""
    stall_improvement: float = 0.01
    """Relative EDE improvement required over K steps (0.01 = 1 %)."""
    limit_margin: float = 0.0
    """m: inside this fraction of its half range next to a joint limit, an input's step pays
    ``limit_weight`` px² at the limit (:mod:`app.control.limit_margin`); 0: off (the paper)."""
    limit_weight: float = 100.0
    """μ, px²: the margin term's weight at the limit (100: as much as 10 px of error)."""
    limit_weight_error_cap: bool = False
    """Cap the weight of ``limit_margin`` (not of the stall-armed margin) at the current
    squared error, μ_k = min(μ, ‖e‖²): the margin keeps a redundant input away from its limit
    while the move is large and never holds the last pixels of a target inside it."""
    limit_margin_on_stall: float = 0.0
    """m: once a stall (``stall_reprobe``) finds an input within one step bound of its limit,
    the margin term with this m (fraction of the half range) applies until the next goal: a
    local step had pinned that input at its limit where the others cannot finish the move;
    0: off."""
    stall_noise_ratio: float = 0.0
    """r: no stall while the smallest EDE of the last K steps is within r standard deviations
    of their EDE (the loop is at its noise floor, a new Ĵ cannot help); 0: off."""
    max_consecutive_solver_failures: int = 5
    """After this many failed solves in a row the status becomes ``fault_solver``."""
    lag_compensation: bool = False
    """Step on (and converge by) the error predicted at the commanded reference,
    e_f + Ĵ(θ_ref − θ_f), instead of the filtered error e_f (the paper). Γ_f lags the robot
    by ~1/Λ (0.5 s, 7 steps at the paper's Λ = 2 1/s and 15 Hz); a bounded step keeps
    moving until Γ_f arrives and overshoots by that lag. θ_f lags the same way, so Ĵ(θ_ref − θ_f)
    is the motion the filter has not shown yet (and the motors have not made yet)."""

    estimator: Estimator = "broyden"
    """How Ĵ learns: ``broyden`` (the paper's rank-one update with rate β) or ``rls``
    (recursive least squares over all secants since the last probe, forgetting factor
    ``rls_forgetting``; :mod:`app.control.rls`). ``rls`` needs ``step_max``."""
    rls_forgetting: float = 0.9
    """λ of ``rls`` in (0, 1]: a secant's weight decays by λ per update (memory ~1/(1 − λ))."""
    excitation: float = 0.0
    """With ``rls``: add this fraction of the step (in step-box units) along the input
    direction Ĵ has learned least about, when the RLS covariance is ill-conditioned
    (:mod:`app.control.excitation`); 0: off (the paper)."""
    excitation_ratio: float = 10.0
    """Condition number of the RLS covariance above which a step is excited."""

    backlash: tuple[float, ...] | None = None
    """Dead band of each input's drive at a reversal, joint units (an actuator fact: gear
    backlash, or a cable's friction loop). Ĵ learns from, and the lag compensation
    predicts with, the input after this play (the motion that reaches the robot),
    y ← clip(y, θ − w/2, θ + w/2), low-pass filtered as θ is. None: none (the paper)."""
    backlash_takeup: float = 0.0
    """Fraction f in [0, 1] of the declared ``backlash`` a reversing step adds to its command
    (backlash inverse, :mod:`app.control.play`): the QP's step is the motion that reaches the
    robot, and the command first crosses the play. 0: off (the paper). Needs ``backlash``
    and ``step_max``."""
    backlash_takeup_min: float = 0.75
    """|Δy| / Δθmax below which an input takes up no play: a small step of either sign near
    the target would jump across the play and back (with 0.25 the cm3 chattered there and
    slipped in contact, 2-4 px a step)."""
    backlash_chatter_steps: int = 0
    """Window, steps: a take-up reversing the same input's previous take-up within it halves
    that input's take-up fraction until the next goal (it crossed more than the real play;
    :class:`app.control.play.TakeUpBrake`). 0: off."""

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def filter_alpha(self) -> float:
        """Discrete filter gain 1 − exp(−Λ dt) (1 when Λ = inf)."""
        return -math.expm1(-self.filter_lambda * self.period_s)


def _validate(c: ControllerConfig) -> None:
    if not 0.0 <= c.beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {c.beta}")
    if not (math.isfinite(c.eps) and c.eps >= 0.0):
        raise ValueError(f"eps must be finite and >= 0, got {c.eps}")
    if not c.filter_lambda > 0.0:  # inf is allowed: no filtering
        raise ValueError(f"filter_lambda must be > 0 1/s (inf: no filter), got {c.filter_lambda}")
    if not (math.isfinite(c.period_s) and c.period_s > 0.0):
        raise ValueError(f"period_s must be finite and > 0 s, got {c.period_s}")
    if c.step_max is not None and not all(math.isfinite(x) and x > 0.0 for x in c.step_max):
        raise ValueError(f"step_max entries must be finite and > 0, got {c.step_max}")
    if c.step_min is not None:
        if not all(math.isfinite(x) and x <= 0.0 for x in c.step_min):
            raise ValueError(f"step_min entries must be finite and <= 0, got {c.step_min}")
        if c.step_max is not None and len(c.step_min) != len(c.step_max):
            raise ValueError("step_min and step_max must have the same length")
    if c.qp_backend not in ("daqp", "piqp"):
        raise ValueError(f"qp_backend must be 'daqp' or 'piqp', got {c.qp_backend!r}")
    if not (math.isfinite(c.damping) and c.damping >= 0.0):
        raise ValueError(f"damping must be finite and >= 0, got {c.damping}")
    if not (math.isfinite(c.min_update_step) and c.min_update_step > 0.0):
        raise ValueError(f"min_update_step must be finite and > 0, got {c.min_update_step}")
    if not 0.0 <= c.gate_fraction < 1.0:
        raise ValueError(f"gate_fraction must be in [0, 1), got {c.gate_fraction}")
    if c.gate_fraction > 0.0 and c.step_max is None:
        raise ValueError("gate_fraction > 0 needs step_max (the gate is relative to Δθmax)")
    if not (math.isfinite(c.reject_ratio) and c.reject_ratio >= 0.0):
        raise ValueError(f"reject_ratio must be finite and >= 0, got {c.reject_ratio}")
    if c.stall_window < 2:
        raise ValueError(f"stall_window must be >= 2 steps, got {c.stall_window}")
    if not 0.0 < c.stall_improvement < 1.0:
        raise ValueError(f"stall_improvement must be in (0, 1), got {c.stall_improvement}")
    if not (math.isfinite(c.limit_margin) and 0.0 <= c.limit_margin <= 1.0):
        raise ValueError(f"limit_margin must be in [0, 1], got {c.limit_margin}")
    if not (math.isfinite(c.limit_margin_on_stall) and 0.0 <= c.limit_margin_on_stall <= 1.0):
        raise ValueError(f"limit_margin_on_stall must be in [0, 1], got {c.limit_margin_on_stall}")
    if not (math.isfinite(c.limit_weight) and c.limit_weight >= 0.0):
        raise ValueError(f"limit_weight must be finite and >= 0, got {c.limit_weight}")
    if not (math.isfinite(c.stall_noise_ratio) and c.stall_noise_ratio >= 0.0):
        raise ValueError(f"stall_noise_ratio must be finite and >= 0, got {c.stall_noise_ratio}")
    if c.estimator not in ("broyden", "rls"):
        raise ValueError(f"estimator must be 'broyden' or 'rls', got {c.estimator!r}")
    if c.estimator == "rls" and c.step_max is None:
        raise ValueError("estimator 'rls' needs step_max (its normalisation)")
    if not 0.0 < c.rls_forgetting <= 1.0:
        raise ValueError(f"rls_forgetting must be in (0, 1], got {c.rls_forgetting}")
    if not (math.isfinite(c.excitation) and 0.0 <= c.excitation <= 1.0):
        raise ValueError(f"excitation must be in [0, 1], got {c.excitation}")
    if not (math.isfinite(c.excitation_ratio) and c.excitation_ratio >= 1.0):
        raise ValueError(f"excitation_ratio must be >= 1, got {c.excitation_ratio}")
    if c.backlash is not None and not all(math.isfinite(w) and w >= 0.0 for w in c.backlash):
        raise ValueError(f"backlash entries must be finite and >= 0, got {c.backlash}")
    if not (math.isfinite(c.backlash_takeup) and 0.0 <= c.backlash_takeup <= 1.0):
        raise ValueError(f"backlash_takeup must be in [0, 1], got {c.backlash_takeup}")
    if c.backlash_takeup > 0.0 and c.step_max is None:
        raise ValueError("backlash_takeup > 0 needs step_max (its minimum step is relative to it)")
    if c.backlash_chatter_steps < 0:
        raise ValueError(f"backlash_chatter_steps must be >= 0, got {c.backlash_chatter_steps}")
    if not 0.0 <= c.backlash_takeup_min <= 1.0:
        raise ValueError(f"backlash_takeup_min must be in [0, 1], got {c.backlash_takeup_min}")
    if c.max_consecutive_solver_failures < 1:
        raise ValueError("max_consecutive_solver_failures must be >= 1")
    if (c.j0.mode == "probe" or c.stall_reprobe) and c.j0.probe_delta is None and not c.step_max:
        raise ValueError("probing needs j0.probe_delta or step_max (the probing move size)")


def paper_config(n_joints: int, step_max: Sequence[float]) -> ControllerConfig:
    """The paper's configuration, exactly: Ĵ(0) = ones, β = 0.7, Λ = 2 1/s, ε = 1 px, 15 Hz.

    Args:
        n_joints: n, the number of controlled inputs.
        step_max: Δθmax per joint (joint units); Δθmin = −Δθmax.

    Raises:
        ValueError: when ``len(step_max) != n_joints`` or a bound is not positive.
    """
    if len(step_max) != n_joints:
        raise ValueError(f"step_max has {len(step_max)} entries for {n_joints} joints")
    return ControllerConfig(
        beta=0.7,
        j0=J0Config(mode="ones", scale=1.0),
        eps=1.0,
        filter_lambda=2.0,
        period_s=1.0 / 15.0,
        step_max=tuple(float(x) for x in step_max),
    )


def robust_config(n_joints: int, step_max: Sequence[float]) -> ControllerConfig:
    """The paper's loop with Ĵ(0) from probing and stall-triggered re-probing.

    On our synthetic plants (tests/control/test_closed_loop.py; 40 targets each, with and
    without 0.3 px noise) this converged on every target, where the paper's configuration
    missed up to 6/40 on the two-segment arm (deadlocks at a joint limit). The
    informativeness gate (``gate_fraction``) is left off: with a dead band (backlash) it
    converged on only 20/40.
    """
    base = paper_config(n_joints, step_max)
    return dataclasses.replace(base, j0=J0Config(mode="probe"), stall_reprobe=True)
