"""``CrtkArm``: the :class:`~app.backend.arm.Arm` protocol on a dVRK PSM over CRTK topics.

The controller speaks in its ``n`` inputs (the joint map's ``[[input]]`` list); the PSM in all
``N`` joints of ``measured_js``. Every ``servo_jp`` goes through the bridge's safety layer:

1. **state gate** - ENABLED, homed, not busy, no FAULT since the last explicit ``enable``,
   joint names matching the joint map;
2. **fresh feedback** - ``measured_js`` and ``setpoint_js`` younger than
   ``safety.feedback_timeout_s``, else hold (and publish ``hold`` once) and report;
3. **tracking monitor** - |setpoint - measured| below ``tracking_fraction`` x tolerance;
4. **absolute command from the latest setpoint** - driven joints from the request (paired
   joints equal), the others held at their setpoint, limits and per-command step clipped
   (:func:`.safety.plan_servo`), sent as the full ``N``-vector (absolute commands are
   idempotent when rosbridge drops or repeats a message; ``servo_jr`` would accumulate).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from app.backend.arm import ArmEvent, ArmFault, ArmState, JointLimits, JointState, OperatingState
from app.backend.crtk import transport as tp
from app.backend.crtk.config import CrtkConfig
from app.backend.crtk.eventlog import EventLog
from app.backend.crtk.feedback import FeedbackStore, FullJointState
from app.backend.crtk.jointmap import JointMap, load_joint_map
from app.backend.crtk.move import CrtkMoveHandle
from app.backend.crtk.msgconv import stamp_to_dict
from app.backend.crtk.safety import check_finite, plan_servo, tracking_excess


class CrtkArm:
    """A dVRK PSM (or the simulated one) as an :class:`~app.backend.arm.Arm`.

    Args:
        config: Where the arm is and how to reach it.
        transport: An open transport to use (not closed by :meth:`close`); None opens one.
        joint_map: A map to use instead of loading ``config.joint_map``.

    Raises:
        ArmFault: when the arm's topics do not answer within ``config.connect_timeout_s`` or
            its joint names do not match the joint map.
        RosUnavailable: when the middleware or its master/server is missing.
    """

    def __init__(
        self,
        config: CrtkConfig | None = None,
        *,
        transport: tp.Transport | None = None,
        joint_map: JointMap | None = None,
    ) -> None:
        self.config = config or CrtkConfig()
        self.map = joint_map or load_joint_map(self.config.joint_map)
        self._name = self.config.arm.strip("/").split("/")[-1]
        self.events = EventLog()
        self.fb = FeedbackStore(self._name, self.map, self.config.joint_names, self.events)
        self._send_lock = threading.Lock()
        self._last_sent: np.ndarray | None = None
        self._last_sent_s = -np.inf
        self._holding = ""
        self.counters = {"sent": 0, "held": 0, "ignored": 0, "step_clipped": 0, "limit_clipped": 0}
        """Commands sent, held by the safety layer, ignored by the state gate, clipped."""
        self._closed = False
        self._owns_transport = transport is None
        self._transport = transport or tp.make_transport(
            self.config.transport,
            ros_master_uri=self.config.ros_master_uri,
            rosbridge_url=self.config.rosbridge_url,
            ros_version=self.config.ros_version,
            connect_timeout_s=self.config.connect_timeout_s,
        )
        try:
            self._open_topics()
            self._wait_connected()
        except BaseException:
            self.close()
            raise

    # --- set-up --------------------------------------------------------------------------------
    def _open_topics(self) -> None:
        t, c, fb = self._transport, self.config, self.fb
        self._subs = [
            t.subscribe(
                c.topic("measured_js"), tp.JOINT_STATE, lambda m: fb.on_joint_state("measured", m)
            ),
            t.subscribe(
                c.topic("setpoint_js"), tp.JOINT_STATE, lambda m: fb.on_joint_state("setpoint", m)
            ),
            t.subscribe(
                c.topic("operating_state"),
                c.operating_state_type,
                fb.on_operating_state,
                queue_length=0,
            ),
            t.subscribe(c.topic("goal_reached"), tp.BOOL, fb.on_goal_reached, queue_length=0),
        ]
        for level, topic in (("error", "error"), ("warning", "warning"), ("info", "status")):
            self._subs.append(
                t.subscribe(c.topic(topic), tp.STRING, self._text_event(level), queue_length=0)
            )
        self._pub = {
            "servo_jp": t.advertise(c.topic("servo_jp"), tp.JOINT_STATE),
            "move_jp": t.advertise(c.topic("move_jp"), tp.JOINT_STATE),
            "state_command": t.advertise(c.topic("state_command"), tp.STRING_STAMPED),
            "hold": t.advertise(c.topic("hold"), tp.EMPTY),
        }

    def _text_event(self, level: str):  # noqa: ANN202 - a transport callback
        return lambda msg: self.events.add(level, str(msg.get("data", "")))

    def _wait_connected(self) -> None:
        fb = self.fb
        ok = fb.wait_for(
            lambda: (
                fb.last_bad_names is not None
                or (fb.measured is not None and fb.setpoint is not None and fb.state is not None)
            ),
            self.config.connect_timeout_s,
        )
        if fb.last_bad_names is not None and not fb.names_ok:
            raise ArmFault(
                f"{self._name}: measured_js joints {list(fb.last_bad_names)} do not match the joint "
                f"map {self.map.source}: expected {fb.expected_names()}. Wrong tool, wrong joint "
                "map or wrong joint_names setting?"
            )
        if ok:
            ok = self._wait_listeners()
            if not ok:
                raise ArmFault(
                    f"{self._name}: nobody subscribes to {self.config.topic('state_command')} and "
                    f"{self.config.topic('servo_jp')} within {self.config.connect_timeout_s:g} s"
                )
        if not ok:
            missing = [
                name
                for name, value in (
                    ("measured_js", fb.measured),
                    ("setpoint_js", fb.setpoint),
                    ("operating_state", fb.state),
                )
                if value is None
            ]
            raise ArmFault(
                f"{self._name}: no {', '.join(missing)} on {self.config.namespace}/ within "
                f"{self.config.connect_timeout_s:g} s over {self._transport.name}. Is the dVRK "
                "(or `ddpmi dvrk-sim`) running, and is the arm namespace right?"
            )

    def _wait_listeners(self) -> bool:
        """Wait until the arm subscribes to our command topics (where the transport can tell)."""
        deadline = time.monotonic() + self.config.connect_timeout_s
        for pub in (self._pub["state_command"], self._pub["servo_jp"]):
            while (n := pub.num_subscribers()) is not None and n == 0:
                if time.monotonic() > deadline:
                    return False
                time.sleep(0.01)
        return True

    # --- Arm protocol: reading -----------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.map.input_names

    @property
    def full_joint_names(self) -> tuple[str, ...]:
        """The PSM's joint names as it publishes them (detected naming style)."""
        return self.map.names(self.fb.style or "plain")

    @property
    def joint_limits(self) -> JointLimits:
        return self.map.input_limits

    def _inputs(self, full: FullJointState | None, what: str) -> JointState:
        if full is None:
            raise ArmFault(f"{self._name}: no {what} received")
        return JointState(
            name=self.joint_names,
            position=self.map.to_inputs(full.position),
            stamp_s=full.stamp_s,
            received_s=full.received_s,
        )

    def measured_js(self) -> JointState:
        return self._inputs(self.fb.measured, "measured_js")

    def setpoint_js(self) -> JointState:
        return self._inputs(self.fb.setpoint, "setpoint_js")

    def measured_js_full(self) -> FullJointState | None:
        """The latest ``measured_js`` with all ``N`` joints (None before the first)."""
        return self.fb.measured

    def setpoint_js_full(self) -> FullJointState | None:
        """The latest ``setpoint_js`` with all ``N`` joints (None before the first)."""
        return self.fb.setpoint

    def operating_state(self) -> OperatingState:
        state = self.fb.state
        if state is None:
            raise ArmFault(f"{self._name}: no operating_state received")
        return state

    def drain_events(self) -> list[ArmEvent]:
        return self.events.drain()

    # --- Arm protocol: streaming ---------------------------------------------------------------
    def _gate(self) -> str:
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
        if self._holding != reason:
            self.events.add("warning", f"{self._name}: holding: {reason}")
            if not self._holding and self.config.safety.send_hold:
                self._pub["hold"].publish({})
            self._holding = reason
        self._last_sent = None

    def servo_jp(self, q: np.ndarray) -> None:
        """Stream an absolute goal for the ``n`` inputs; ignored unless ready (see module doc).

        Raises:
            ValueError: on a wrong shape or a non-finite value (nothing is sent).
        """
        u = check_finite(q, len(self.joint_names))
        safety, fb = self.config.safety, self.fb
        with self._send_lock:
            reason = self._gate()
            if reason:
                self.counters["ignored"] += 1
                self.events.add(
                    "warning",
                    f"{self._name}: servo_jp ignored: {reason}",
                    key=f"gate:{reason}",
                    every_s=2.0,
                )
                return
            now = time.monotonic()
            measured, setpoint = fb.measured, fb.setpoint
            assert measured is not None and setpoint is not None
            age = now - min(measured.received_s, setpoint.received_s)
            if age > safety.feedback_timeout_s:
                self._hold(
                    f"stale feedback ({age * 1e3:.0f} ms > {safety.feedback_timeout_s * 1e3:.0f} ms)"
                )
                return
            excess = tracking_excess(
                setpoint.position, measured.position, self.map.tolerance, safety.tracking_fraction
            )
            if np.any(excess):
                names = [n for n, e in zip(self.full_joint_names, excess, strict=True) if e]
                self._hold(
                    f"tracking error on {names} above {safety.tracking_fraction:g} x tolerance"
                )
                return
            recent = now - self._last_sent_s < safety.echo_window_s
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
                return
            if self._holding:
                self.events.add("info", f"{self._name}: streaming resumed")
                self._holding = ""
            self._count_clips(plan.step_clipped, plan.limit_clipped)
            self._last_sent, self._last_sent_s = plan.command, now
            self._publish_js("servo_jp", plan.command)
            self.counters["sent"] += 1

    def _count_clips(self, step: np.ndarray, limit: np.ndarray) -> None:
        if np.any(step):
            self.counters["step_clipped"] += 1
            self.events.add(
                "info",
                f"{self._name}: servo_jp step clipped to max_step",
                key="step_clip",
                every_s=5.0,
            )
        if np.any(limit):
            self.counters["limit_clipped"] += 1
            self.events.add(
                "warning",
                f"{self._name}: servo_jp clipped to the joint limits",
                key="limit_clip",
                every_s=5.0,
            )

    def _publish_js(self, topic: str, q: np.ndarray) -> None:
        self._pub[topic].publish(
            {
                "header": {"stamp": stamp_to_dict(time.time()), "frame_id": ""},
                "name": list(self.full_joint_names),
                "position": [float(v) for v in q],
            }
        )

    def hold(self) -> None:
        with self._send_lock:
            self._last_sent = None
        self._pub["hold"].publish({})

    def move_jp(self, q: np.ndarray) -> CrtkMoveHandle:
        """Start a ``move_jp`` to the inputs ``q`` (limits clipped; the dVRK interpolates).

        Raises:
            ValueError: bad ``q``. ArmFault: the arm is not ready.
        """
        u = check_finite(q, len(self.joint_names), "move_jp")
        with self._send_lock:
            reason = self._gate()
            if reason:
                raise ArmFault(f"{self._name}: move_jp refused: {reason}")
            assert self.fb.setpoint is not None
            goal = np.clip(
                self.map.to_joints(u, self.fb.setpoint.position), self.map.lower, self.map.upper
            )
            handle = CrtkMoveHandle(
                self.fb, goal, self.map.max_step, resend=lambda: self._publish_js("move_jp", goal)
            )
            self._last_sent = None
            self._publish_js("move_jp", goal)
        return handle

    # --- Arm protocol: state -------------------------------------------------------------------
    def _command(self, command: str) -> None:
        self._pub["state_command"].publish(
            {"header": {"stamp": stamp_to_dict(time.time()), "frame_id": ""}, "string": command}
        )

    def _request(self, command: str, done: Callable[[int, float], bool], timeout_s: float) -> None:
        """Send ``command`` until ``done(seq0, t0)`` holds or ``timeout_s`` passes.

        The command is re-sent every 0.5 s while the arm shows no reaction at all: ROS 1 drops
        what a new publisher sends before its subscribers connect, rosbridge may drop anything.

        Raises:
            ArmFault: on timeout or when the arm ends up in FAULT (unless that was asked for).
        """
        fb = self.fb
        seq0, t0 = fb.state_seq, time.monotonic()
        deadline = t0 + timeout_s
        self._command(command)
        while not fb.wait_for(
            lambda: done(seq0, t0), min(0.5, max(0.0, deadline - time.monotonic()))
        ):
            if time.monotonic() >= deadline:
                raise ArmFault(
                    f"{self._name}: {command} failed: state {fb.state} after {timeout_s:g} s"
                )
            if fb.state_seq == seq0:
                self._command(command)
        state = fb.state
        if state is not None and state.state is ArmState.FAULT:
            raise ArmFault(f"{self._name}: {command} failed: the arm is in FAULT")

    def _reached(self, want: ArmState) -> Callable[[int, float], bool]:
        fb = self.fb

        def done(seq0: int, _t0: float) -> bool:
            s = fb.state
            return s is not None and (
                s.state is want or (fb.state_seq > seq0 and s.state is ArmState.FAULT)
            )

        return done

    def enable(self) -> None:
        """Request ENABLED (also from FAULT: the only way the bridge resumes after a fault)."""
        with self._send_lock:
            self.fb.fault_latched = False
            self._last_sent, self._holding = None, ""
        self._request("enable", self._reached(ArmState.ENABLED), self.config.enable_timeout_s)

    def disable(self) -> None:
        with self._send_lock:
            self._last_sent = None
        self._request("disable", self._reached(ArmState.DISABLED), self.config.enable_timeout_s)

    def home(self) -> None:
        """Home and wait until ENABLED, homed and not busy (``config.home_timeout_s``)."""
        state = self.operating_state()
        if state.state is not ArmState.ENABLED or self.fb.fault_latched:
            raise ArmFault(f"{self._name}: home needs ENABLED (now {state.state.value})")
        fb = self.fb

        def homed(seq0: int, t0: float) -> bool:
            s = fb.state
            if s is None:
                return False
            if fb.state_seq > seq0 and s.state is not ArmState.ENABLED:
                return True  # disabled or faulted while homing: reported below
            # re-homing a homed arm may change nothing: accept it once no change came for 0.5 s
            return s.ready and (fb.state_seq > seq0 or time.monotonic() - t0 > 0.5)

        self._request("home", homed, self.config.home_timeout_s)
        if not self.operating_state().ready:
            raise ArmFault(f"{self._name}: home failed: state {fb.state}")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for handle in [*getattr(self, "_subs", []), *getattr(self, "_pub", {}).values()]:
            handle.close()
        if self._owns_transport:
            self._transport.close()
