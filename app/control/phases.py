r"""Online phase labels: learning, converging, contact (singularity), converged.

The paper observes three phases in every run: *learning* (Ĵ is wrong, EDE may grow),
*converging* (EDE falls), and in obstructed scenes a *singularity* phase in which the
tendons pull but the tip barely moves because it pushes an obstacle. This module
labels them online from signals the controller already has.

Signals (Δθ and ΔΓ filtered alike, :math:`p_k = \hat J_{k-1} \Delta\theta_k` the
prediction of the pre-update estimate):

.. math::

    r_\parallel = \frac{\Delta\Gamma^\top p}{\lVert p\rVert^2}, \qquad
    \nu = \frac{\lVert \Delta\Gamma - p\rVert}{\lVert p\rVert}

:math:`r_\parallel \approx 1` in free motion, :math:`< 1` when motion is blocked and
:math:`> 1` on release. A step is *informative* only when :math:`\lVert p\rVert \ge p_{min}`.

State machine (see ``shared/notes/control.md``):

* LEARNING until :math:`\nu < \nu_{learned}` on ``learned_steps`` consecutive
  informative steps (the detector is armed only after learning);
* CONVERGING: one-sided CUSUM :math:`S \leftarrow \max(0, S + \max(0, 1 - r_\parallel) - k)`;
  CONTACT when :math:`S > h` or when YMM drops below ``w_ref / ymm_drop``
  (``w_ref`` an EMA of YMM while converging);
* CONTACT: CUSUM on release :math:`S \leftarrow \max(0, S + \max(0, r_\parallel - 1) - k)`;
  back to CONVERGING when :math:`S > h` or YMM recovers above ``ymm_drop`` times its
  contact value, once CONTACT has lasted ``contact_min_steps``;
* CONVERGED whenever the controller reports EDE ≤ ε; it is left (for CONVERGING) only after
  ``converged_exit_steps`` consecutive steps without, so that pixel noise around ε does not
  flip the label every step.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

LEARNING = "learning"
CONVERGING = "converging"
CONTACT = "contact"
CONVERGED = "converged"


@dataclasses.dataclass(frozen=True)
class PhaseConfig:
    """Thresholds of the phase detector."""

    p_min: float = 0.5
    """Smallest predicted feature motion ‖Ĵ Δθ‖ that counts as informative, feature units (px)."""
    nu_learned: float = 0.35
    """Relative innovation below which a step counts as well predicted."""
    learned_steps: int = 4
    """Consecutive well-predicted informative steps that end the learning phase."""
    cusum_drift: float = 0.15
    """CUSUM allowance k subtracted each step."""
    cusum_threshold: float = 0.6
    """CUSUM alarm level h."""
    ymm_drop: float = 3.0
    """Contact when YMM falls below the free-motion reference divided by this (0 disables)."""
    ymm_ema: float = 0.1
    """EMA weight of the free-motion YMM reference."""
    converged_exit_steps: int = 3
    """Consecutive steps with EDE > ε before CONVERGED is left (1: at once)."""
    contact_min_steps: int = 6
    """Steps CONTACT lasts at least before a release ends it (the cm3's dead band made the
    label flip every few steps; the battery merges contacts closer than 5 steps anyway)."""


class PhaseUpdate(NamedTuple):
    """Result of one :meth:`PhaseDetector.update`."""

    phase: str
    """Label after this step."""
    changed: bool
    """True when the label changed at this step."""
    r_parallel: float
    """Blocked-motion ratio this step (NaN when not informative)."""
    innovation: float
    """Relative innovation ν this step (NaN when not informative)."""


class PhaseDetector:
    """Labels each control step; feed it once per step with :meth:`update`."""

    def __init__(self, config: PhaseConfig | None = None) -> None:
        self.config = config or PhaseConfig()
        self.reset()

    def reset(self) -> None:
        """Back to LEARNING with empty statistics."""
        self.phase = LEARNING
        self._label = LEARNING
        self._good = 0
        self._cusum = 0.0
        self._w_ref: float | None = None
        self._w_contact: float | None = None
        self._armed = False
        self._not_converged = 0
        self._contact_steps = 0

    @property
    def armed(self) -> bool:
        """True once learning has ended (contact detection active)."""
        return self._armed

    def update(
        self,
        *,
        dgamma: np.ndarray,
        prediction: np.ndarray,
        ymm: float,
        converged: bool,
        probing: bool = False,
        theta: np.ndarray | None = None,
        points: np.ndarray | None = None,
        points_valid: np.ndarray | None = None,
    ) -> PhaseUpdate:
        """Advance one step.

        Args:
            dgamma: Measured filtered feature change ΔΓ, ``(N,)``.
            prediction: Predicted change Ĵ_{k-1} Δθ_k of the pre-update estimate, ``(N,)``.
            ymm: Yoshikawa manipulability of the post-update estimate.
            converged: The controller reports EDE ≤ ε.

        Returns:
            The label after this step and the signals behind it.
        """
        cfg = self.config
        r_par, nu = _signals(dgamma, prediction, cfg.p_min)
        informative = np.isfinite(r_par)

        if converged:
            self.phase = CONVERGED
            self._cusum = 0.0
            self._not_converged = 0
        elif self.phase == CONVERGED and self._not_converged + 1 < cfg.converged_exit_steps:
            self._not_converged += 1
        elif not self._armed:
            if informative:
                self._good = self._good + 1 if nu < cfg.nu_learned else 0
                if self._good >= cfg.learned_steps:
                    self._armed = True
                    self.phase = CONVERGING
                    self._w_ref = ymm if np.isfinite(ymm) else None
        else:
            if self.phase == CONVERGED:
                self.phase = CONVERGING
            if self.phase == CONVERGING:
                self._update_free(r_par, ymm, informative)
            else:
                self._update_contact(r_par, ymm, informative)
        label = LEARNING if probing else self.phase
        changed = label != self._label
        self._label = label
        return PhaseUpdate(label, changed, r_par, nu)

    def _update_free(self, r_par: float, ymm: float, informative: bool) -> None:
        cfg = self.config
        if informative:
            self._cusum = max(0.0, self._cusum + max(0.0, 1.0 - r_par) - cfg.cusum_drift)
        ymm_alarm = (
            cfg.ymm_drop > 0
            and self._w_ref is not None
            and np.isfinite(ymm)
            and ymm < self._w_ref / cfg.ymm_drop
        )
        if self._cusum > cfg.cusum_threshold or ymm_alarm:
            self.phase = CONTACT
            self._cusum = 0.0
            self._contact_steps = 0
            self._w_contact = ymm if np.isfinite(ymm) else None
        elif np.isfinite(ymm) and informative:
            w = self._w_ref
            self._w_ref = ymm if w is None else (1 - cfg.ymm_ema) * w + cfg.ymm_ema * ymm

    def _update_contact(self, r_par: float, ymm: float, informative: bool) -> None:
        cfg = self.config
        if informative:
            self._cusum = max(0.0, self._cusum + max(0.0, r_par - 1.0) - cfg.cusum_drift)
        if np.isfinite(ymm) and self._w_contact is not None:
            self._w_contact = min(self._w_contact, ymm)
        ymm_release = (
            cfg.ymm_drop > 0
            and self._w_contact is not None
            and np.isfinite(ymm)
            and self._w_contact > 0
            and ymm > cfg.ymm_drop * self._w_contact
        )
        self._contact_steps += 1
        held = self._contact_steps < cfg.contact_min_steps
        if not held and (self._cusum > cfg.cusum_threshold or ymm_release):
            self.phase = CONVERGING
            self._cusum = 0.0
            if np.isfinite(ymm):
                self._w_ref = ymm


def _signals(dgamma: np.ndarray, prediction: np.ndarray, p_min: float) -> tuple[float, float]:
    """``(r_parallel, innovation)``, both NaN when the step is not informative."""
    p = np.asarray(prediction, dtype=float)
    g = np.asarray(dgamma, dtype=float)
    pp = float(p @ p)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))) or pp < p_min * p_min:
        return float("nan"), float("nan")
    return float(g @ p) / pp, float(np.linalg.norm(g - p)) / np.sqrt(pp)
