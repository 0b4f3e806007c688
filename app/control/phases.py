r"""Online phase labels: learning, converging, contact (singularity), converged.

The paper observes three phases in every run: *learning* (Ĵ is wrong, EDE may grow),
*converging* (EDE falls), and in obstructed scenes a *singularity* phase in which the
tendons pull but the tip barely moves because it pushes an obstacle. This module labels
them online, model-free, from the inputs θ and **every point the camera tracks** (not only
the goal's): a :class:`~app.control.body_motion.BodyMotion` model learns how the whole
body moves in free motion and is frozen while contact is suspected, so that a contact
stays visible for as long as it lasts (the controller's Ĵ absorbs it within a step).

Per control step, over the body model's window (ΔX all points, p = J_b Δθ its prediction):

.. math::

    r = \frac{\Delta X^\top p}{\lVert p\rVert^2}

:math:`r \approx 1` in free motion, :math:`< 1` when the body is held back. A window is
*informative* when :math:`\lVert p\rVert \ge p_{min}` and the model has seen such moves.

Slack and backlash (the cm3's dead band) also hold the body back, but only right after an
input reverses, and then *nothing* moves: a window counts towards contact only when no
input that contributes to the prediction reversed in its last ``reversal_window`` steps, or
when the body still moved (‖ΔX‖ above ``moved_fraction`` of ‖p‖).

State machine:

* LEARNING until the body model predicts ``learned_steps`` consecutive informative windows
  with :math:`|r - 1| < ` ``learned_tolerance`` (and while the controller probes);
* CONVERGING: one-sided CUSUM :math:`S \leftarrow \max(0, S + \min(1 - r, 1.5) - k)`,
  CONTACT when :math:`S > h`; the body model learns only while :math:`S = 0`;
* CONTACT (the body model frozen): back to CONVERGING after ``release_steps`` consecutive
  informative windows with :math:`r > 1 - ` ``release_tolerance`` (the body moves freely
  again), once CONTACT has lasted ``contact_min_steps``;
* CONVERGED whenever the controller reports EDE ≤ ε; it is left only after
  ``converged_exit_steps`` consecutive steps without, so that pixel noise around ε does not
  flip the label every step.

Priority of the label: CONVERGED, then CONTACT, then LEARNING (while the controller probes
or before the model is learned), then CONVERGING. Without tracked points the detector falls
back on the controller's own prediction (``dgamma``/``prediction``) with the same logic.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from app.control.body_motion import BodyMotion, BodyMotionConfig, Window

LEARNING = "learning"
CONVERGING = "converging"
CONTACT = "contact"
CONVERGED = "converged"


@dataclasses.dataclass(frozen=True)
class PhaseConfig:
    """Thresholds of the phase detector."""

    body: BodyMotionConfig = BodyMotionConfig()
    """The all-points motion model (window, forgetting)."""
    noise_px: float = 0.5
    """Initial guess of the pixel noise σ of one point coordinate, px (then estimated online
    from the free-motion residuals)."""
    noise_ema: float = 0.02
    """EMA weight of the online noise estimate per learned window."""
    model_error: float = 0.2
    """Relative error κ of the body model's prediction in free motion (linearisation,
    forgetting): the ratio's spread is √(2σ²/‖p‖² + κ²)."""
    blocked_ratio: float = 0.5
    """The alternative hypothesis: in contact the body moves r₁ of what free motion would."""
    alarm_llr: float = 6.0
    """CUSUM level h of the log-likelihood ratio (blocked against free) that raises CONTACT."""
    release_llr: float = 6.0
    """The same level, for free against blocked, that ends CONTACT."""
    learn_below: float = 0.25
    """The body model learns only while the CUSUM is below this fraction of ``alarm_llr``."""
    p_min: float = 0.5
    """Smallest predicted motion ‖J_b Δθ‖ of all points over the window that carries
    information, px (the likelihood ratio weighs the rest by ‖p‖²)."""
    learn_gate: float = 2.0
    """The body model learns a window only when its r is within this many spreads of 1
    (a blocked window is not learned as free motion)."""
    max_uncertainty: float = 1.0
    """A window counts only when ΔθᵀPΔθ (scaled) is below this: the model has seen such moves."""
    arm_updates: int = 8
    """Learned windows (after probing) before contact detection is armed."""
    slack_resume: float = 0.5
    """An input that reversed is taken as slack (contributing nothing) until a window shows
    at least this fraction of its predicted contribution (the cable took up its slack)."""
    slack_max_steps: int = 40
    """Steps after a reversal after which an input counts as driving again in any case."""
    contact_min_steps: int = 6
    """Steps CONTACT lasts at least before a release ends it."""
    converged_exit_steps: int = 3
    """Consecutive steps with EDE > ε before CONVERGED is left (1: at once)."""


class PhaseUpdate(NamedTuple):
    """Result of one :meth:`PhaseDetector.update`."""

    phase: str
    """Label after this step."""
    changed: bool
    """True when the label changed at this step."""
    r_parallel: float
    """Blocked-motion ratio r this step (NaN when not informative)."""
    innovation: float
    """Relative innovation ‖ΔX − p‖/‖p‖ this step (NaN when not informative)."""


class PhaseDetector:
    """Labels each control step; feed it once per step with :meth:`update`."""

    def __init__(self, config: PhaseConfig | None = None) -> None:
        self.config = config or PhaseConfig()
        self._body = BodyMotion(self.config.body)
        self.reset()

    def reset(self) -> None:
        """Back to LEARNING with empty statistics and an empty body model."""
        self.phase = LEARNING
        self._label = LEARNING
        self._body.reset()
        self._var = 2.0 * self.config.noise_px**2
        self._cusum = 0.0
        self._release = 0.0
        self._armed = False
        self._learned = 0
        self._not_converged = 0
        self._contact_steps = 0
        self._last_sign: np.ndarray | None = None
        self._since_reversal: np.ndarray | None = None
        self._slack: np.ndarray | None = None
        self._prev_theta: np.ndarray | None = None

    @property
    def armed(self) -> bool:
        """True once learning has ended (contact detection active)."""
        return self._armed

    def update(
        self,
        *,
        dgamma: np.ndarray,
        prediction: np.ndarray,
        ymm: float = float("nan"),
        converged: bool = False,
        probing: bool = False,
        theta: np.ndarray | None = None,
        points: np.ndarray | None = None,
        points_valid: np.ndarray | None = None,
    ) -> PhaseUpdate:
        """Advance one step.

        Args:
            dgamma: Measured filtered goal-feature change ΔΓ, ``(N,)`` (used without points).
            prediction: The controller's Ĵ_{k-1} Δθ_k, ``(N,)`` (used without points).
            ymm: Yoshikawa manipulability of Ĵ (not used; kept for the callers).
            converged: The controller reports EDE ≤ ε.
            probing: The controller is probing (re-learning Ĵ): LEARNING unless in contact.
            theta: Measured inputs θ, ``(n,)`` joint units.
            points: Every tracked point, ``(M, D)`` px (raw, as the tracker gives them).
            points_valid: ``(M,)`` bool, False for points the tracker lost.

        Returns:
            The label after this step and the signals behind it.
        """
        del ymm
        cfg = self.config
        win = self._window(dgamma, prediction, theta, points, points_valid)
        self._track_reversals(theta)
        r, nu, llr = self._evidence(win)
        slack = self._slack is not None and bool(self._slack.any())

        if converged:
            self.phase = CONVERGED
            self._cusum = 0.0
            self._not_converged = 0
        elif self.phase == CONVERGED and self._not_converged + 1 < cfg.converged_exit_steps:
            self._not_converged += 1
        elif self.phase == CONTACT:
            self._update_contact(llr)
        else:
            if self.phase == CONVERGED:
                self.phase = CONVERGING if self._armed else LEARNING
            if self._armed:
                self._update_free(llr)
        learn = (
            win is not None
            and win.dtheta.size > 0
            and self.phase != CONTACT
            and not slack
            and self._cusum < cfg.learn_below * cfg.alarm_llr
            and not abs(r - 1.0) > cfg.learn_gate * self._spread
        )
        if learn and self._body.learn(win):
            e = win.dx - win.prediction
            self._var += cfg.noise_ema * (float(e @ e) / e.size - self._var)
            if not probing:
                self._learned += 1
        if not self._armed and not probing and self._learned >= cfg.arm_updates:
            self._armed = True
            if self.phase == LEARNING:
                self.phase = CONVERGING

        label = self.phase
        if probing and label == CONVERGING:
            label = LEARNING
        changed = label != self._label
        self._label = label
        return PhaseUpdate(label, changed, r, nu)

    def _evidence(self, win: Window | None) -> tuple[float, float, float]:
        """``(r, innovation, llr)``: the blocked-motion ratio, ‖ΔX − p‖/‖p‖ and the
        log-likelihood ratio of "blocked" (r = r₁) against "free" (r = 1) of this window
        (0 when it carries no information or the shortfall is slack)."""
        cfg = self.config
        nan = float("nan")
        self._spread = float("inf")
        if win is None or win.uncertainty > cfg.max_uncertainty:
            return nan, nan, 0.0
        g = win.dx
        p = self._active_prediction(win)
        pp = float(p @ p)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))) or pp < cfg.p_min**2:
            return nan, nan, 0.0
        r = float(g @ p) / pp
        nu = float(np.linalg.norm(g - p)) / np.sqrt(pp)
        var_r = self._var * (1.0 + win.uncertainty) / pp + cfg.model_error**2
        self._spread = float(np.sqrt(var_r))
        r1 = cfg.blocked_ratio
        rc = min(max(r, -1.0), 2.0)
        llr = (1.0 - r1) * (1.0 + r1 - 2.0 * rc) / (2.0 * var_r)
        return r, nu, llr / self._body.config.window

    # ---------------------------------------------------------------- signals
    def _window(self, dgamma, prediction, theta, points, valid) -> Window | None:
        if theta is not None and points is not None:
            return self._body.observe(theta, points, valid)
        g = np.asarray(dgamma, dtype=float)
        p = np.asarray(prediction, dtype=float)
        return Window(g, np.zeros(0), p, 0.0)

    def _track_reversals(self, theta: np.ndarray | None) -> None:
        """Steps since each input last reversed its direction of motion."""
        if theta is None:
            return
        th = np.asarray(theta, dtype=float)
        if self._prev_theta is None or self._prev_theta.shape != th.shape:
            self._prev_theta = th
            self._last_sign = np.zeros(th.size)
            self._since_reversal = np.full(th.size, 10**6)
            self._slack = np.zeros(th.size, dtype=bool)
            return
        sign = np.sign(th - self._prev_theta)
        self._prev_theta = th
        moving = sign != 0
        reversed_ = moving & (self._last_sign != 0) & (sign != self._last_sign)
        self._since_reversal = np.where(reversed_, 0, self._since_reversal + 1)
        self._last_sign = np.where(moving, sign, self._last_sign)
        self._slack = (self._slack | reversed_) & (self._since_reversal < self.config.slack_max_steps)

    def _active_prediction(self, win: Window) -> np.ndarray:
        """The prediction without the inputs in their slack after a reversal; an input
        leaves its slack once the window shows ``slack_resume`` of its contribution."""
        if self._slack is None or not self._slack.any() or win.dtheta.size == 0:
            return win.prediction
        J = self._body.jacobian
        cols = J * win.dtheta  # contribution of each input, (2M, n)
        active = cols[:, ~self._slack].sum(axis=1)
        rest = win.dx - active
        for j in np.flatnonzero(self._slack):
            cc = float(cols[:, j] @ cols[:, j])
            if cc >= self.config.p_min**2 and float(rest @ cols[:, j]) >= self.config.slack_resume * cc:
                self._slack[j] = False
        return cols[:, ~self._slack].sum(axis=1)

    # ---------------------------------------------------------------- states
    def _update_free(self, llr: float) -> None:
        cfg = self.config
        self._cusum = max(0.0, self._cusum + llr)
        if self._cusum > cfg.alarm_llr:
            self.phase = CONTACT
            self._cusum = 0.0
            self._release = 0.0
            self._contact_steps = 0

    def _update_contact(self, llr: float) -> None:
        cfg = self.config
        self._contact_steps += 1
        self._release = max(0.0, self._release - llr)
        if self._contact_steps >= cfg.contact_min_steps and self._release > cfg.release_llr:
            self.phase = CONVERGING
            self._release = 0.0


