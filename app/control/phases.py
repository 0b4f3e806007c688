r"""Online phase labels: learning, converging, contact (singularity), converged.

The paper observes three phases in every run: *learning* (Ĵ is wrong, EDE may grow),
*converging* (EDE falls), and in obstructed scenes a *singularity* phase in which the
tendons pull but the tip barely moves because it pushes an obstacle. This module labels
them online and model-free from the inputs θ and **every point the camera tracks** (not
only the goal's): a :class:`~app.control.body_motion.BodyMotion` model learns how the whole
body moves in free motion, and is not taught windows that look blocked, so a contact stays
visible for as long as it lasts (the controller's Ĵ absorbs it within a step or two).

Per step, over the body model's window (ΔX all points, :math:`p = J_b \Delta\theta` its
prediction without the inputs in slack, see below):

.. math::

    r = \frac{\Delta X^\top p}{\lVert p\rVert^2}, \qquad
    \sigma_r^2 = \frac{2\sigma^2 (1 + q)}{\lVert p\rVert^2} + \kappa^2, \qquad
    \ell = \frac{(1 - r_1)(1 + r_1 - 2r)}{2\sigma_r^2\, w}

:math:`r \approx 1` in free motion and :math:`< 1` when the body is held back; ℓ is the
log-likelihood ratio of "blocked" (:math:`r = r_1`) against "free" (:math:`r = 1`) for a
ratio measured with spread :math:`\sigma_r` (pixel noise σ, the model's own uncertainty q,
its relative error κ), divided by the window w because successive windows overlap. Slow
motion (small ‖p‖) thus weighs little, a clear shortfall of a large move a lot.

**Slack.** A tendon's slack or backlash also holds the body back, but only right after an
input *with play* reverses (the drive's declared dead band ``backlash``, as the controller
gets it; an input without play, like the EndoWrist's, never enters slack: before this, every
roll reversal masked the contact that followed it for up to ``slack_max_steps``). After such a
reversal (of an input that had moved ``slack_min_run`` steps one way), windows carry no
evidence until the reversed inputs have moved their play since, or ``slack_resume_steps``
consecutive windows show the body moving as predicted again (:math:`r \ge`
``slack_resume``), or ``slack_max_steps`` have passed. A contact made right after a reversal
is thus seen a few steps late, the price of never calling slack a contact.

State machine (docs/design/control.md):

* LEARNING until the body model has learned ``arm_updates`` windows after probing, and
  while the controller probes (CONTACT keeps its label through a probe);
* CONVERGING: CUSUM :math:`S \leftarrow \max(0, S + \ell)`, CONTACT when
  :math:`S > h` (``alarm_llr``);
* CONTACT: :math:`R \leftarrow \max(0, R - \ell)`; back to CONVERGING when
  :math:`R > h_{rel}` (the body moves freely again) or after ``release_idle`` steps
  without a window that looks blocked, once CONTACT has lasted ``contact_min_steps``;
* CONVERGED whenever the controller reports EDE ≤ ε; left only after
  ``converged_exit_steps`` consecutive steps without, so that pixel noise around ε does
  not flip the label every step.

Without tracked points (``theta``/``points`` None) the same test runs on the controller's
own ΔΓ and Ĵ Δθ (no slack handling, no model of its own).
"""

from __future__ import annotations

import dataclasses
import math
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
    noise_px: float = 0.3
    """Pixel noise σ of one point coordinate, px."""
    model_error: float = 0.1
    """Relative error κ of the body model's prediction in free motion (linearisation,
    forgetting, excitation)."""
    model_error_ema: float = 0.0
    """EMA weight of the online estimate of κ² from the free-motion ratios (0: fixed κ)."""
    model_error_min: float = 0.1
    """Floor of the online κ."""
    blocked_ratio: float = 0.5
    """The alternative hypothesis: in contact the body moves r₁ of what free motion would."""
    alarm_llr: float = 4.0
    """CUSUM level h of the log-likelihood ratio (blocked against free) that raises CONTACT."""
    release_llr: float = 4.0
    """The same level, free against blocked, that ends CONTACT."""
    release_idle: int = 30
    """CONTACT also ends after this many steps without a window that looks blocked."""
    learn_gate: float = 2.0
    """A window whose r is more than this many spreads σ_r off 1 is an outlier (a blocked
    window is not taught to the model of free motion as such; symmetric, to stay unbiased)..."""
    outlier_weight: float = 0.1
    """...and is learned with this weight only (a persistent change, e.g. a model that was
    wrong, is still learned, over ~1/weight windows)."""
    p_min: float = 0.3
    """Smallest predicted motion ‖p‖ of all points over the window that is used, px."""
    arm_updates: int = 3
    """Windows learned after probing before contact detection is armed."""
    arm_consistent: int = 0
    """...and consecutive used windows predicted within ``learn_gate`` spreads (0: none)."""
    slack_resume: float = 0.7
    """After an input reverses, windows with r below this are slack (no evidence, nothing
    learned) until one shows the body moving again with r at least this."""
    slack_resume_steps: int = 2
    """Consecutive such windows that end slack."""
    slack_min_run: int = 3
    """A reversal counts only after this many steps of motion in the previous direction."""
    slack_max_steps: int = 40
    """Steps after a reversal after which slack ends in any case."""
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
    """Blocked-motion ratio r this step (NaN when the window was not used)."""
    innovation: float
    """Relative innovation ‖ΔX − p‖/‖p‖ this step (NaN when the window was not used)."""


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
        self._cusum = 0.0
        self._kappa2 = self.config.model_error**2
        self._release = 0.0
        self._idle = 0
        self._armed = False
        self._learned = 0
        self._good = 0
        self._not_converged = 0
        self._contact_steps = 0
        self._prev_theta: np.ndarray | None = None
        self._last_sign: np.ndarray | None = None
        self._slack = False
        self._slack_steps = 0
        self._play_left = np.zeros(0)
        self._resumed = 0
        self._run: np.ndarray | None = None

    @property
    def armed(self) -> bool:
        """True once learning has ended (contact detection active)."""
        return self._armed

    def update(
        self,
        *,
        dgamma: np.ndarray,
        prediction: np.ndarray,
        ymm: float = math.nan,
        converged: bool = False,
        probing: bool = False,
        theta: np.ndarray | None = None,
        points: np.ndarray | None = None,
        points_valid: np.ndarray | None = None,
        step_scale: np.ndarray | None = None,
        backlash: np.ndarray | None = None,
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
            step_scale: the controller's step box Δθmax, ``(n,)`` joint units: the body
                model's input scale (None: its running max).
            backlash: the drive's play per input, ``(n,)`` joint units (None: none): only
                a reversal of an input with play enters slack.

        Returns:
            The label after this step and the signals behind it.
        """
        del ymm
        cfg = self.config
        own = theta is not None and points is not None
        if theta is not None and points is not None:
            win = self._body.observe(theta, points, points_valid, step_scale)
            self._track_reversals(np.asarray(theta, dtype=float), backlash)
        else:
            win = Window(np.asarray(dgamma, float), np.zeros(0), np.asarray(prediction, float), 0.0)
        r, nu, llr, spread = self._evidence(win)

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

        self._learn(win, r, spread, probing, own)
        if not own and math.isfinite(r) and not probing:
            self._learned += 1  # no model of its own: the controller's Ĵ is taken as learned
        if not self._armed and not probing and math.isfinite(r):
            self._good = self._good + 1 if abs(r - 1.0) <= cfg.learn_gate * spread else 0
        if (
            not self._armed
            and not probing
            and self._learned >= cfg.arm_updates
            and self._good >= cfg.arm_consistent
        ):
            self._armed = True
            if self.phase == LEARNING:
                self.phase = CONVERGING
        label = self.phase
        if probing and label == CONVERGING:
            label = LEARNING
        changed = label != self._label
        self._label = label
        return PhaseUpdate(label, changed, r, nu)

    # ---------------------------------------------------------------- signals
    def _evidence(self, win: Window | None) -> tuple[float, float, float, float]:
        """``(r, innovation, llr, σ_r)`` of this window (NaN, NaN, 0, inf when unused)."""
        cfg = self.config
        unused = (math.nan, math.nan, 0.0, math.inf)
        if win is None:
            return unused
        g, p = win.dx, win.prediction
        pp = float(p @ p)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))) or pp < cfg.p_min**2:
            return unused
        r = float(g @ p) / pp
        nu = float(np.linalg.norm(g - p)) / math.sqrt(pp)
        if self._slack:
            self._resumed = self._resumed + 1 if r >= cfg.slack_resume else 0
            if self._resumed < cfg.slack_resume_steps and np.any(self._play_left > 0):
                return r, nu, 0.0, math.inf  # the cable may still be taking up its slack
            self._slack = False
        noise_r = 2.0 * cfg.noise_px**2 * (1.0 + win.uncertainty) / pp
        var_r = noise_r + self._kappa2
        if cfg.model_error_ema > 0 and self.phase != CONTACT and self._cusum == 0.0:
            dev2 = min((r - 1.0) ** 2, 9.0 * var_r) - noise_r  # robust: clipped at 3σ
            k2 = self._kappa2 + cfg.model_error_ema * (dev2 - self._kappa2)
            self._kappa2 = max(k2, cfg.model_error_min**2)
        r1 = cfg.blocked_ratio
        rc = min(max(r, -1.0), 2.0)
        llr = (1.0 - r1) * (1.0 + r1 - 2.0 * rc) / (2.0 * var_r) / cfg.body.window
        return r, nu, llr, math.sqrt(var_r)

    def _track_reversals(self, th: np.ndarray, backlash: np.ndarray | None) -> None:
        """Enter slack when an input with play reverses after a sustained move (a dithering
        input, reversing every step or two, stays inside its play and changes nothing);
        count down the play the reversed inputs still have to take up."""
        prev, last, run = self._prev_theta, self._last_sign, self._run
        if prev is None or last is None or run is None or prev.shape != th.shape:
            self._prev_theta, self._last_sign = th, np.zeros(th.size)
            self._run = np.zeros(th.size, dtype=int)
            self._play_left = np.zeros(th.size)
            return
        play = np.zeros(th.size) if backlash is None else np.asarray(backlash, dtype=float)
        if play.shape != th.shape:
            play = np.zeros(th.size)
        move = th - prev
        sign = np.sign(move)
        self._prev_theta = th
        moving = sign != 0
        flipped = moving & (last != 0) & (sign != last)
        entering = flipped & (run >= self.config.slack_min_run) & (play > 0)
        if np.any(entering):
            self._slack, self._slack_steps, self._resumed = True, 0, 0
            self._play_left = np.where(entering, play, self._play_left) - np.abs(move)
        elif self._slack:
            self._slack_steps += 1
            self._play_left = self._play_left - np.abs(move)
            self._slack = self._slack_steps < self.config.slack_max_steps
        self._run = np.where(flipped, 1, np.where(moving, run + 1, run))
        self._last_sign = np.where(moving, sign, last)

    def _learn(self, win: Window | None, r: float, spread: float, probing: bool, own: bool) -> None:
        """Teach the body model this window (outliers with a small weight; nothing in
        CONTACT)."""
        cfg = self.config
        if not own or win is None or self.phase == CONTACT:
            return
        weight = 1.0
        if self._armed and math.isfinite(r) and abs(r - 1.0) > cfg.learn_gate * spread:
            weight = cfg.outlier_weight  # symmetric, so that what is learned stays unbiased
        if self._body.learn(win, weight) and not probing:
            self._learned += 1

    # ---------------------------------------------------------------- states
    def _update_free(self, llr: float) -> None:
        self._cusum = max(0.0, self._cusum + llr)
        if self._cusum > self.config.alarm_llr:
            self.phase = CONTACT
            self._cusum = 0.0
            self._release = 0.0
            self._idle = 0
            self._contact_steps = 0

    def _update_contact(self, llr: float) -> None:
        cfg = self.config
        self._contact_steps += 1
        self._release = max(0.0, self._release - llr)
        self._idle = 0 if llr > 0.0 else self._idle + 1
        if self._contact_steps >= cfg.contact_min_steps and (
            self._release > cfg.release_llr or self._idle >= cfg.release_idle
        ):
            self.phase = CONVERGING
            self._release = 0.0
