"""``CrtkArm``: the :class:`~app.interfaces.arm.Arm` protocol on a dVRK PSM over CRTK topics.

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

import time

import numpy as np

from app.backend.crtk import state_request
from app.backend.crtk import transport as tp
from app.backend.crtk.config import CrtkConfig
from app.backend.crtk.eventlog import EventLog
from app.backend.crtk.feedback import FeedbackStore, FullJointState
from app.backend.crtk.jointmap import JointMap, load_joint_map
from app.backend.crtk.move import CrtkMoveHandle
from app.backend.crtk.msgconv import stamp_to_dict
from app.backend.crtk.safety import check_finite
from app.backend.crtk.streamer import ServoStreamer
from app.interfaces.arm import (
    ArmEvent,
    ArmFault,
    ArmJointStates,
    ArmState,
    JointLimits,
    JointState,
    OperatingState,
)


class CrtkArm:
    """A dVRK PSM (or the simulated one) as an :class:`~app.interfaces.arm.Arm`.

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
        self.streamer = ServoStreamer(
            self._name,
            self.map,
            self.config.safety,
            self.fb,
            self.events,
            send_hold=lambda: self._pub["hold"].publish({}),
        )
        self._closed = False
        self._last_servo: JointState | None = None
        self._owns_transport = transport is None
        self._transport = transport or self.config.open_transport(self.config.connect_timeout_s)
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

    def all_joint_states(self) -> ArmJointStates | None:
        """All ``N`` joints as the PSM publishes them, and the last ``servo_jp`` sent
        (:class:`~app.interfaces.arm.PublishesAllJoints`); None before the first feedback."""
        m, sp = self.fb.measured, self.fb.setpoint
        if m is None or sp is None:
            return None
        return ArmJointStates(_full(m), _full(sp), self._last_servo)

    def operating_state(self) -> OperatingState:
        state = self.fb.state
        if state is None:
            raise ArmFault(f"{self._name}: no operating_state received")
        return state

    def drain_events(self) -> list[ArmEvent]:
        return self.events.drain()

    # --- Arm protocol: streaming ---------------------------------------------------------------
    @property
    def counters(self) -> dict[str, int]:
        """Commands sent, held by the safety layer, ignored by the state gate, clipped."""
        return self.streamer.counters

    def servo_jp(self, q: np.ndarray) -> None:
        """Stream an absolute goal for the ``n`` inputs; ignored unless ready (see module doc).

        Raises:
            ValueError: on a wrong shape or a non-finite value (nothing is sent).
        """
        u = check_finite(q, len(self.joint_names))
        with self.streamer.lock:
            command = self.streamer.plan(u, self.full_joint_names)
            if command is not None:
                sent_s = time.time()
                self._publish_js("servo_jp", command, sent_s)
                self._last_servo = JointState(
                    self.full_joint_names, np.array(command, float), sent_s, time.monotonic()
                )

    def _publish_js(self, topic: str, q: np.ndarray, stamp_s: float | None = None) -> None:
        """Publish a full joint command stamped ``stamp_s`` (Unix time, s; None: now)."""
        self._pub[topic].publish(
            {
                "header": {"stamp": stamp_to_dict(stamp_s or time.time()), "frame_id": ""},
                "name": list(self.full_joint_names),
                "position": [float(v) for v in q],
            }
        )

    def hold(self) -> None:
        with self.streamer.lock:
            self.streamer.forget()
        self._pub["hold"].publish({})

    def move_jp(self, q: np.ndarray) -> CrtkMoveHandle:
        """Start a ``move_jp`` to the inputs ``q`` (limits clipped; the dVRK interpolates).

        Raises:
            ValueError: bad ``q``. ArmFault: the arm is not ready.
        """
        u = check_finite(q, len(self.joint_names), "move_jp")
        with self.streamer.lock:
            reason = self.streamer.gate()
            if reason:
                raise ArmFault(f"{self._name}: move_jp refused: {reason}")
            assert self.fb.setpoint is not None
            goal = np.clip(
                self.map.to_joints(u, self.fb.setpoint.position), self.map.lower, self.map.upper
            )
            handle = CrtkMoveHandle(
                self.fb, goal, self.map.max_step, resend=lambda: self._publish_js("move_jp", goal)
            )
            self.streamer.forget()
            self._publish_js("move_jp", goal)
        return handle

    # --- Arm protocol: state -------------------------------------------------------------------
    def _command(self, command: str) -> None:
        self._pub["state_command"].publish(
            {"header": {"stamp": stamp_to_dict(time.time()), "frame_id": ""}, "string": command}
        )

    def _request(self, command: str, done: state_request.Done, timeout_s: float) -> None:
        state_request.request(self.fb, lambda: self._command(command), command, done, timeout_s)

    def enable(self) -> None:
        """Request ENABLED (also from FAULT: the only way the bridge resumes after a fault)."""
        with self.streamer.lock:
            self.fb.fault_latched = False
            self.streamer.forget()
        done = state_request.reached(self.fb, ArmState.ENABLED)
        self._request("enable", done, self.config.enable_timeout_s)

    def disable(self) -> None:
        with self.streamer.lock:
            self.streamer.forget()
        done = state_request.reached(self.fb, ArmState.DISABLED)
        self._request("disable", done, self.config.enable_timeout_s)

    def home(self) -> None:
        """Home and wait until ENABLED, homed and not busy (``config.home_timeout_s``)."""
        state = self.operating_state()
        if state.state is not ArmState.ENABLED or self.fb.fault_latched:
            raise ArmFault(f"{self._name}: home needs ENABLED (now {state.state.value})")
        self._request("home", state_request.homed(self.fb), self.config.home_timeout_s)
        if not self.operating_state().ready:
            raise ArmFault(f"{self._name}: home failed: state {self.fb.state}")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for handle in [*getattr(self, "_subs", []), *getattr(self, "_pub", {}).values()]:
            handle.close()
        if self._owns_transport:
            self._transport.close()


def _full(js: FullJointState) -> JointState:
    return JointState(js.name, js.position, js.stamp_s, js.received_s, js.velocity, js.effort)
