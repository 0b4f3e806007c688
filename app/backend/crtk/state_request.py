"""``state_command`` requests: send until the arm's ``operating_state`` shows the result.

ROS 1 drops what a new publisher sends before its subscribers have connected, and rosbridge
may drop any message, so a request is re-sent every 0.5 s while the arm shows no reaction
at all (no new ``operating_state``). Re-sending ``enable``/``disable`` is harmless; ``home`` is
only re-sent when the arm did not react, i.e. did not start homing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from app.backend.crtk.feedback import FeedbackStore
from app.interfaces.arm import ArmFault, ArmState

#: ``done(seq0, t0)``: the request's goal, given the state counter and time when it was sent.
Done = Callable[[int, float], bool]


def request(
    fb: FeedbackStore, send: Callable[[], None], what: str, done: Done, timeout_s: float
) -> None:
    """Call ``send()`` until ``done`` holds or ``timeout_s`` (s) passes.

    Raises:
        ArmFault: on timeout, or when the arm ends up in FAULT.
    """
    seq0, t0 = fb.state_seq, time.monotonic()
    deadline = t0 + timeout_s
    send()
    while not fb.wait_for(lambda: done(seq0, t0), min(0.5, max(0.0, deadline - time.monotonic()))):
        if time.monotonic() >= deadline:
            raise ArmFault(f"{fb.arm}: {what} failed: state {fb.state} after {timeout_s:g} s")
        if fb.state_seq == seq0:
            send()
    if fb.state is not None and fb.state.state is ArmState.FAULT:
        raise ArmFault(f"{fb.arm}: {what} failed: the arm is in FAULT")


def reached(fb: FeedbackStore, want: ArmState) -> Done:
    """Done when the state is ``want``, or when a new state after the request is FAULT."""

    def done(seq0: int, _t0: float) -> bool:
        s = fb.state
        return s is not None and (
            s.state is want or (fb.state_seq > seq0 and s.state is ArmState.FAULT)
        )

    return done


def homed(fb: FeedbackStore) -> Done:
    """Done when ready again (or no longer ENABLED after the request: reported by the caller).

    Re-homing a homed arm may change nothing at all: that counts once 0.5 s passed unchanged.
    """

    def done(seq0: int, t0: float) -> bool:
        s = fb.state
        if s is None:
            return False
        if fb.state_seq > seq0 and s.state is not ArmState.ENABLED:
            return True
        return s.ready and (fb.state_seq > seq0 or time.monotonic() - t0 > 0.5)

    return done
