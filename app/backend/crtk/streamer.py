"""The stateful half of the bridge's safety layer: decide, per ``servo_jp``, what may be sent.

:class:`ServoStreamer` owns the state gate, the freshness and tracking checks, the memory of
the previous command (for :func:`.safety.plan_servo`'s second step box) and the hold
episodes (one event and one ``hold`` per episode, "streaming resumed" when it ends).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from app.backend.crtk.config import SafetyConfig
from app.backend.crtk.eventlog import EventLog
from app.backend.crtk.feedback import FeedbackStore
from app.backend.crtk.jointmap import JointMap
from app.backend.crtk.safety import plan_servo, tracking_excess


class ServoStreamer:
    """Filters the bridge's ``servo_jp`` stream.

    Args:
        name: Arm name for messages.
        joint_map: Limits, step caps and tolerances.
        safety: Thresholds.
        fb: The arm's feedback.
        events: Where holds and clips are reported.
        send_hold: Publishes ``hold`` to the arm.
    """

    def __init__(
        self,
        name: str,
        joint_map: JointMap,
        safety: SafetyConfig,
        fb: FeedbackStore,
        events: EventLog,
        send_hold: Callable[[], None],
    ) -> None:
        self.name, self.map, self.safety, self.fb, self.events = name, joint_map, safety, fb, events
        self._send_hold = send_hold
        self.lock = threading.Lock()
        """Held while a command is planned and published (keeps the stream ordered)."""
        self.counters = {"sent": 0, "held": 0, "ignored": 0, "step_clipped": 0, "limit_clipped": 0}
        """Commands sent, held by the safety layer, ignored by the state gate, clipped."""
        self._last_sent: np.ndarray | None = None
        self._last_sent_s = -np.inf
        self._holding = ""

    def forget(self) -> None:
        """Drop the previous command and the hold episode (after enable, hold, move_jp)."""
        self._last_sent, self._holding = None, ""

    def gate(self) -> str:
        """Why the arm may not be commanded now ("" when it may)."""
        fb = self.fb
        if not fb.names_ok:
            return "joint names do not match the joint map"
        if fb.fault_latched:
            return "FAULT since the last enable; call enable()"
        if fb.state is None or fb.measured is None or fb.setpoint is None:
            return "no feedback yet"
        if not fb.state.ready:
            s = fb.state
            return f"arm not ready ({s.state.value}, homed={s.is_homed}, busy={s.is_busy})"
        return ""

    def _hold(self, reason: str) -> None:
        self.counters["held"] += 1
        if self._holding != reason:  # one event per episode, and per kind at most every 2 s
            self.events.add(
                "warning", f"{self.name}: holding: {reason}", key=f"hold:{reason[:12]}", every_s=2.0
            )
            if not self._holding and self.safety.send_hold:
                self._send_hold()
            self._holding = reason
        self._last_sent = None

    def plan(self, u: np.ndarray, names: tuple[str, ...]) -> np.ndarray | None:
        """The full joint command for inputs ``u`` ``(n,)``, or None (ignored or held).

        Call with :attr:`lock` held; publish the result before releasing it.
        """
        reason = self.gate()
        if reason:
            self.counters["ignored"] += 1
            self.events.add(
                "warning",
                f"{self.name}: servo_jp ignored: {reason}",
                key=f"gate:{reason}",
                every_s=2.0,
            )
            return None
        now, s = time.monotonic(), self.safety
        measured, setpoint = self.fb.measured, self.fb.setpoint
        assert measured is not None and setpoint is not None
        age = now - min(measured.received_s, setpoint.received_s)
        if age > s.feedback_timeout_s:
            self._hold(f"stale feedback ({age * 1e3:.0f} ms > {s.feedback_timeout_s * 1e3:.0f} ms)")
            return None
        excess = tracking_excess(
            setpoint.position, measured.position, self.map.tolerance, s.tracking_fraction
        )
        if np.any(excess):
            bad = [n for n, e in zip(names, excess, strict=True) if e]
            self._hold(f"tracking error on {bad} above {s.tracking_fraction:g} x tolerance")
            return None
        recent = now - self._last_sent_s < s.echo_window_s
        plan = plan_servo(
            self.map.to_joints(u, setpoint.position),
            setpoint.position,
            self.map.lower,
            self.map.upper,
            self.map.max_step,
            self._last_sent if recent else None,
        )
        if plan.command is None:
            self._hold(plan.reason)
            return None
        if self._holding:
            self.events.add("info", f"{self.name}: streaming resumed", key="resumed", every_s=2.0)
            self._holding = ""
        if np.any(plan.step_clipped):
            self.counters["step_clipped"] += 1
            self.events.add(
                "info", f"{self.name}: servo_jp step clipped to max_step", key="step", every_s=5.0
            )
        if np.any(plan.limit_clipped):
            self.counters["limit_clipped"] += 1
            self.events.add(
                "warning",
                f"{self.name}: servo_jp clipped to the joint limits",
                key="limit",
                every_s=5.0,
            )
        self._last_sent, self._last_sent_s = plan.command, now
        self.counters["sent"] += 1
        return plan.command
