"""The watchdog half of an engine step (a mixin of ``SessionEngine``): what the engine does
when the data are not fit to act on. The decisions themselves live in
:mod:`app.backend.engine_guards`; this applies them: hold, report once, FAULT on timeout.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from app.backend.arm import JointState
from app.backend.engine_guards import at_boundary, predicted_decrease
from app.backend.telemetry import EngineState

log = logging.getLogger(__name__)

#: States in which the engine streams commands to the arm.
ACTIVE = (EngineState.RUNNING, EngineState.CONVERGED)


class Watchdogs:
    """Stale arm feedback, unusable features, missing frames, unreachable goals."""

    def _feedback_stale(self, js: JointState, sp: JointState) -> bool:
        """True (hold) while the arm's feedback is older than ``feedback_timeout_s``; reported
        once per episode, FAULT past ``feedback_fault_s`` while running."""
        cfg = self.config
        if self.parts.lockstep:
            return False  # the engine itself advances the arm: its feedback is never late
        now = time.monotonic()
        age = now - min(js.received_s, sp.received_s)
        if age <= cfg.feedback_timeout_s:
            if self.feedback_gap.back():
                self.emit("arm", "arm feedback is fresh again: control resumes")
                self._rebase_controller()  # θ moved unseen: no Broyden update across the gap
            return False
        duration = self.feedback_gap.missing(now)
        if not self.feedback_gap.reported:
            self.feedback_gap.reported = True
            with self._arm_lock:
                try:
                    self.parts.arm.hold()
                except Exception as exc:  # noqa: BLE001 - the link may be what failed
                    log.error("hold failed on stale feedback: %s", exc)
            self.emit("arm", f"arm feedback is {age * 1e3:.0f} ms old (limit "
                      f"{cfg.feedback_timeout_s * 1e3:.0f} ms): holding", "warning",
                      age_s=age)  # fmt: skip
        if self.state in ACTIVE and duration + cfg.feedback_timeout_s > cfg.feedback_fault_s:
            self.fault(f"arm feedback stale for more than {cfg.feedback_fault_s:g} s")
        return True

    def _tracking_hold(self, idx: list[int], valid: np.ndarray, why: str) -> str:
        """Hold on unusable features: report once, FAULT after ``tracking_timeout_s``."""
        now = self.t_s
        lost = []
        if not why:
            lost = [self.parts.marker_names[i] for i, ok in zip(idx, valid, strict=True) if not ok]
            why = f"markers: {', '.join(lost)}" if lost else "features not finite"
        if self._last_valid_t is None:
            self._last_valid_t = now
        if now - self._last_valid_t > self.config.tracking_timeout_s:
            self.fault(f"tracking lost for more than {self.config.tracking_timeout_s:g} s ({why})",
                       markers=lost)  # fmt: skip
        elif self._prev_status != "hold_invalid":
            self.emit("tracking", f"tracking lost ({', '.join(lost) or why}): holding",
                      "warning", markers=lost)  # fmt: skip
        self._prev_status = "hold_invalid"
        return "hold_invalid"

    def _no_frame(self) -> str:
        """Hold without a new frame: report from the second step on, FAULT after the timeout."""
        now = self.t_s
        duration = self.frame_gap.missing(now)
        if self._last_valid_t is None:
            self._last_valid_t = now
        if now - self._last_valid_t > self.config.tracking_timeout_s:
            self.fault(f"no camera frame for more than {self.config.tracking_timeout_s:g} s")
        elif (
            duration >= self.config.frame_gap_report_s
            and self.frame_gap.steps >= 2
            and not self.frame_gap.reported
        ):
            self.frame_gap.reported = True
            self.emit("tracking", f"no new camera frame for {duration:.2f} s: holding", "warning")
        return "no_frame"

    def _stalled(self, status: str, state: Any) -> bool:
        """Unreachable-goal check: no EDE progress over a window spent mostly at an input's
        limit -> report, hold, PAUSED; a stall inside the limits with no predicted way
        forward is reported as a stuck controller (no hold)."""
        key = (id(self.goal), id(self.controller))
        if key != self._stall_key or self.state is not EngineState.RUNNING:
            self._stall_key = key
            self.stall_watch.reset()
            return False
        if status not in ("ok", "probing", "solver_failed", "settling"):
            return False
        predicted = predicted_decrease(state.J, state.error, np.asarray(state.last_dtheta))
        step_max = self.controller_config.step_max
        boundary = at_boundary(step_max, state.lb, state.ub)
        verdict = self.stall_watch.update(float(state.ede), predicted, boundary)
        if not verdict.stalled:
            return False
        window = self.config.unreachable_window_s
        if not verdict.at_boundary:
            if not verdict.no_way_forward:
                return False  # a slow phase inside the workspace (contact, slack): go on
            # inside the limits the goal may well be reachable: the estimate is what is stuck
            self.emit("stalled",
                      f"no EDE progress for {window:g} s (EDE {state.ede:.2f}) and the estimate"
                      " predicts none, inside the joint limits: the controller is stuck, not the"
                      " goal (re-probe, or set another goal)",
                      "warning", ede=float(state.ede), best_ede=verdict.best_ede, window_s=window)  # fmt: skip
            self.stall_watch.reset()
            return False
        self.emit("unreachable",
                  f"no EDE progress for {window:g} s (EDE {state.ede:.2f}, best {verdict.best_ede:.2f}):"
                  " the goal looks unreachable; holding (Resume to try again, or set another goal)",
                  "warning", ede=float(state.ede), best_ede=verdict.best_ede, window_s=window)  # fmt: skip
        with self._arm_lock:
            self.parts.arm.hold()
        self.state = EngineState.PAUSED
        self._stall_key = None
        return True
