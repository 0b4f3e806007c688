"""``move_jp`` handles: wait for the dVRK's trajectory to end (``goal_reached`` or ``is_busy``)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from app.backend.crtk.feedback import FeedbackStore
from app.interfaces.arm import ArmState


class CrtkMoveHandle:
    """A ``move_jp`` sent at :attr:`sent_s`.

    The move has ended when a ``goal_reached`` message arrives after it was sent, or when
    ``is_busy`` rose and fell again after it was sent; it failed on FAULT or a False
    ``goal_reached``. While the arm shows no reaction, :meth:`wait` re-sends the goal (at most
    three times, 0.5 s apart): the same absolute goal, so a duplicate is harmless.

    Args:
        fb: The bridge's feedback store.
        goal: ``(N,)`` joint goal sent, rad or m.
        tolerance: ``(N,)`` how close the setpoint must come to count as reached (busy edge case).
    """

    def __init__(
        self,
        fb: FeedbackStore,
        goal: np.ndarray,
        tolerance: np.ndarray,
        resend: Callable[[], None] | None = None,
    ) -> None:
        self._fb = fb
        self.goal = goal
        self._tol = tolerance
        self._resend = resend
        self.sent_s = time.monotonic()

    def _result(self) -> bool | None:
        """True/False when the move ended (reached or not), None while it runs."""
        fb = self._fb
        for t, value in fb.goal_reached:
            if t >= self.sent_s:
                return value
        if fb.state is not None and fb.state.state is not ArmState.ENABLED and fb.state_seq:
            if fb.busy_rise_s >= self.sent_s or fb.state.state is ArmState.FAULT:
                return False
        if fb.busy_rise_s >= self.sent_s and fb.busy_fall_s > fb.busy_rise_s:
            sp = fb.setpoint
            return bool(sp is not None and np.all(np.abs(sp.position - self.goal) <= self._tol))
        return None

    def is_busy(self) -> bool:
        with self._fb.cond:
            return self._result() is None

    def wait(self, timeout_s: float | None = None) -> bool:
        result: list[bool] = []

        def ended() -> bool:
            r = self._result()
            if r is not None:
                result.append(r)
            return r is not None

        deadline = time.monotonic() + (timeout_s if timeout_s is not None else 1e9)
        resends = 0
        while not self._fb.wait_for(ended, min(0.5, max(0.0, deadline - time.monotonic()))):
            if time.monotonic() >= deadline:
                return False
            # no reaction at all: the goal was probably lost (new publisher, rosbridge drop)
            if self._resend is not None and resends < 3 and self._fb.busy_rise_s < self.sent_s:
                resends += 1
                self._resend()
        return bool(result and result[-1])
