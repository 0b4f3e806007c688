"""What the bridge knows about the arm: the latest CRTK feedback, kept by transport callbacks.

One :class:`FeedbackStore` per bridge. Transport threads call the ``on_*`` methods; the bridge
reads snapshots and waits on conditions (``wait_for``). Joint names are checked on every
``measured_js``/``setpoint_js`` against the joint map in either dVRK naming style.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from app.backend.crtk.eventlog import EventLog
from app.backend.crtk.jointmap import JointMap, NameStyle
from app.backend.crtk.msgconv import stamp_from_dict
from app.backend.crtk.transport import Message
from app.interfaces.arm import ArmState, OperatingState


class FullJointState(NamedTuple):
    """All ``N`` joints of one ``measured_js`` or ``setpoint_js`` message."""

    name: tuple[str, ...]
    """Joint names as received."""
    position: np.ndarray
    """``(N,)`` rad or m."""
    stamp_s: float
    """Header stamp, s (robot clock)."""
    received_s: float
    """Local ``time.monotonic()`` at arrival, s."""
    velocity: np.ndarray | None = None
    """``(N,)`` rad/s or m/s when the message carries all ``N`` (else None)."""
    effort: np.ndarray | None = None
    """``(N,)`` N m or N when the message carries all ``N`` (else None)."""


def _optional(values: object, n: int) -> np.ndarray | None:
    """A finite ``(n,)`` vector, or None (CRTK leaves velocity/effort empty when unknown)."""
    try:
        a = np.asarray(values if values is not None else (), dtype=float)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) and np.all(np.isfinite(a)) else None


class FeedbackStore:
    """Latest feedback of one arm, thread-safe.

    Args:
        arm: Arm name for messages (``PSM1``).
        joint_map: The map whose joint names the feedback must carry.
        naming: Accepted naming style, or ``"auto"`` for either.
        events: Where state changes and name problems are reported.
    """

    def __init__(self, arm: str, joint_map: JointMap, naming: str, events: EventLog) -> None:
        self.arm = arm
        self._map = joint_map
        self._styles: tuple[NameStyle, ...] = ("plain", "outer") if naming == "auto" else (naming,)  # type: ignore[assignment]
        self._events = events
        self.cond = threading.Condition()
        self.measured: FullJointState | None = None
        self.setpoint: FullJointState | None = None
        self.state: OperatingState | None = None
        self.state_seq = 0
        """Number of ``operating_state`` messages received."""
        self.style: NameStyle | None = None
        """Naming style detected from the first valid message."""
        self.names_ok = False
        self.last_bad_names: tuple[str, ...] | None = None
        self.fault_latched = False
        """Set on FAULT; only an explicit ``enable`` clears it (never automatic)."""
        self.busy_rise_s = -1.0
        self.busy_fall_s = -1.0
        self.goal_reached: list[tuple[float, bool]] = []

    # --- names ---------------------------------------------------------------------------------
    def _match(self, names: tuple[str, ...]) -> NameStyle | None:
        for style in self._styles:
            if names == self._map.names(style):
                return style
        return None

    def expected_names(self) -> str:
        """Human-readable list of the accepted joint-name sets."""
        return " or ".join(str(list(self._map.names(s))) for s in self._styles)

    # --- callbacks (transport threads) ---------------------------------------------------------
    def on_joint_state(self, kind: str, msg: Message) -> None:
        """``kind`` is ``"measured"`` or ``"setpoint"``."""
        now = time.monotonic()
        names = tuple(msg.get("name", ()))
        position = np.asarray(msg.get("position", ()), dtype=float)
        stamp = stamp_from_dict(msg.get("header", {}).get("stamp", 0))
        if stamp == 0.0:  # CRTK: a zero stamp marks invalid data; it must not refresh freshness
            self._events.add(
                "warning",
                f"{self.arm}: {kind}_js with stamp 0 (invalid data)",
                key=f"stamp0:{kind}",
                every_s=5.0,
            )
            return
        if not np.all(np.isfinite(position)):
            self._events.add(
                "error",
                f"{self.arm}: {kind}_js with non-finite positions (ignored)",
                key=f"nan:{kind}",
                every_s=5.0,
            )
            return
        style = self._match(names)
        with self.cond:
            if style is None or position.shape != (len(names),):
                if self.names_ok or self.last_bad_names != names:
                    self._events.add(
                        "error",
                        f"{self.arm}: {kind}_js joints {list(names)} do not match the joint map "
                        f"({self._map.source}): expected {self.expected_names()}; commands blocked",
                    )
                self.names_ok = False
                self.last_bad_names = names
                self.cond.notify_all()
                return
            if self.style is None:
                self.style = style
            self.names_ok = style == self.style
            snapshot = FullJointState(
                names,
                position,
                stamp,
                now,
                _optional(msg.get("velocity"), len(names)),
                _optional(msg.get("effort"), len(names)),
            )
            if kind == "measured":
                self.measured = snapshot
            else:
                self.setpoint = snapshot
            self.cond.notify_all()

    def on_operating_state(self, msg: Message) -> None:
        now = time.monotonic()
        raw = str(msg.get("state", "")).upper()
        try:
            state = ArmState(raw)
        except ValueError:
            self._events.add(
                "error", f"{self.arm}: unknown operating state {raw!r}; treated as FAULT"
            )
            state = ArmState.FAULT
        new = OperatingState(state, bool(msg.get("is_homed")), bool(msg.get("is_busy")))
        with self.cond:
            old, self.state = self.state, new
            self.state_seq += 1
            if new.is_busy and not (old and old.is_busy):
                self.busy_rise_s = now
            if not new.is_busy and old is not None and old.is_busy:
                self.busy_fall_s = now
            if state is ArmState.FAULT and not self.fault_latched:
                self.fault_latched = True
                self._events.add(
                    "error",
                    f"{self.arm}: FAULT; streaming stopped. Motion needs an explicit enable "
                    "(the bridge never re-enables by itself)",
                )
            elif old != new:
                self._events.add(
                    "info",
                    f"{self.arm}: {state.value}, homed={new.is_homed}, busy={new.is_busy}",
                )
            self.cond.notify_all()

    def on_goal_reached(self, msg: Message) -> None:
        with self.cond:
            self.goal_reached.append((time.monotonic(), bool(msg.get("data"))))
            del self.goal_reached[:-16]
            self.cond.notify_all()

    # --- waiting -------------------------------------------------------------------------------
    def wait_for(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) until ``predicate()`` holds; called with the lock held."""
        with self.cond:
            return self.cond.wait_for(predicate, timeout=timeout_s)
