"""A simulated dVRK PSM on ROS 1: any :class:`~app.interfaces.arm.Arm` behind the CRTK topics.

The node publishes what a dVRK 2.x PSM publishes and obeys what it obeys (topic names, types,
rates, naming style and message texts as on a dVRK 2.x PSM; docs/design/crtk.md):

* ``measured_js`` / ``setpoint_js`` (all ``N`` joints of the joint map) at ``rate_hz``;
* ``operating_state`` (latched, on change), ``error`` / ``warning`` / ``status`` (latched);
* ``goal_reached`` after every ``move_jp``;
* subscribes to ``state_command`` (enable, disable, home, pause, resume), ``servo_jp``,
  ``move_jp`` and ``hold``.

Like the dVRK, ``servo_jp`` must carry exactly ``N`` positions, is ignored with the throttled
warning ``"PSM1: servo_jp, arm not ready"`` unless ENABLED and homed, is clipped to the joint
limits, and a goal farther than a joint's PID tolerance from the measured position faults the
arm (``"PSM1: received [PSM1_PID: tracking error, mask (...)]"``). Joints no input drives are
virtual: they take their setpoint at once. The wrapped arm's inputs map to joints through the
same joint map the bridge uses. The camera, if any, is published by :mod:`.image_publisher`.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from typing import Any, Literal

import numpy as np

from app.backend.crtk._rospy import ensure_node
from app.backend.crtk.jointmap import JointMap, load_joint_map
from app.backend.crtk.msgconv import message_class
from app.interfaces.arm import Arm, ArmFault, ArmState, OperatingState


@dataclasses.dataclass(frozen=True)
class PsmNodeConfig:
    """Topics and rates of the simulated PSM."""

    arm: str = "PSM1"
    """Namespace, as on the dVRK (``PSM1``); may be nested (``sim/PSM1``)."""
    joint_map: str = "snake5mm"
    """Joint map (built-in name or TOML path) linking the wrapped arm's inputs to PSM joints."""
    joint_names: Literal["plain", "outer"] = "plain"
    """Publish dVRK 2.3+ names (``plain``) or the ``outer_*`` names of dVRK 2.0-2.2."""
    rate_hz: float = 100.0
    """Rate of ``measured_js``/``setpoint_js``, Hz (the dVRK's default ``-p 0.01``)."""
    operating_state_type: str = "crtk_msgs/OperatingState"
    """Type of ``operating_state`` (``crtk_msgs/operating_state`` before crtk_msgs 1.1.0)."""
    warning_every_s: float = 1.0
    """Throttle of repeated warnings (``servo_jp, arm not ready``), s."""


class PsmNode:
    """Serve ``arm`` as a dVRK PSM on this process's ROS 1 node.

    Args:
        arm: The arm to expose (its ``joint_names`` must be the joint map's inputs).
        config: Namespace, joint map, rate.
        joint_map: A map to use instead of loading ``config.joint_map``.
        master: ROS master URI (None: ``$ROS_MASTER_URI``).
    """

    def __init__(
        self,
        arm: Arm,
        config: PsmNodeConfig | None = None,
        *,
        joint_map: JointMap | None = None,
        master: str | None = None,
    ) -> None:
        self.config = c = config or PsmNodeConfig()
        self.map = jm = joint_map or load_joint_map(c.joint_map)
        if tuple(arm.joint_names) != jm.input_names:
            raise ValueError(
                f"the arm's inputs {list(arm.joint_names)} are not the joint map's inputs "
                f"{list(jm.input_names)} ({jm.source})"
            )
        self.arm = arm
        self.name = c.arm.strip("/").split("/")[-1]
        self._ns = "/" + c.arm.strip("/")
        self._names = list(jm.names(c.joint_names))
        self._virtual_sp = jm.home.copy()
        self._lock = threading.RLock()  # serialises calls into the arm (except blocking home)
        self._overlay: ArmState | None = None  # node-level FAULT (tracking error) or PAUSED
        self._last_warn: dict[str, float] = {}
        self._commands: queue.Queue[str | None] = queue.Queue()
        self._stop = threading.Event()
        self._published_state: OperatingState | None = None
        self.counters = {"servo_jp": 0, "ignored": 0, "faults": 0, "published": 0}
        """Messages handled, ignored, tracking faults raised, joint-state pairs published."""
        rospy = self._rospy = ensure_node("dvrk_sim", master)
        msgs = self._msg = {
            name: message_class(t)
            for name, t in (
                ("js", "sensor_msgs/JointState"),
                ("str", "std_msgs/String"),
                ("bool", "std_msgs/Bool"),
                ("empty", "std_msgs/Empty"),
                ("state", c.operating_state_type),
                ("cmd", "crtk_msgs/StringStamped"),
            )
        }
        pub = lambda topic, cls, latch=False: rospy.Publisher(  # noqa: E731
            self._ns + "/" + topic, cls, queue_size=10, latch=latch
        )
        self._pubs = {
            "measured_js": pub("measured_js", msgs["js"]),
            "setpoint_js": pub("setpoint_js", msgs["js"]),
            "operating_state": pub("operating_state", msgs["state"], True),
            "error": pub("error", msgs["str"], True),
            "warning": pub("warning", msgs["str"], True),
            "status": pub("status", msgs["str"], True),
            "goal_reached": pub("goal_reached", msgs["bool"]),
        }
        sub = lambda topic, cls, cb: rospy.Subscriber(self._ns + "/" + topic, cls, cb)  # noqa: E731
        self._subs = [
            sub("state_command", msgs["cmd"], lambda m: self._commands.put(m.string)),
            sub("servo_jp", msgs["js"], self._on_servo_jp),
            sub("move_jp", msgs["js"], self._on_move_jp),
            sub("hold", msgs["empty"], lambda _m: self._call(self.arm.hold)),
        ]
        self._threads = [
            threading.Thread(target=self._publish_loop, name=f"{self.name}-publish", daemon=True),
            threading.Thread(target=self._command_loop, name=f"{self.name}-commands", daemon=True),
        ]
        for t in self._threads:
            t.start()
        self._say("status", f"{self.name}: simulated PSM ready ({jm.description})")

    # --- helpers -------------------------------------------------------------------------------
    def _call(self, fn: Any, *args: Any) -> Any:
        with self._lock:
            return fn(*args)

    def _say(self, level: str, text: str, throttle: bool = False) -> None:
        if throttle:
            key, now = f"{level}:{text}", time.monotonic()  # repeats of one text are throttled
            if now - self._last_warn.get(key, -1e9) < self.config.warning_every_s:
                return
            self._last_warn[key] = now
        self._pubs[level].publish(self._msg["str"](data=text))

    def effective_state(self) -> OperatingState:
        """The state the node publishes: the arm's, unless the node faulted or paused it."""
        state = self._call(self.arm.operating_state)
        if self._overlay is not None:
            return OperatingState(self._overlay, state.is_homed, False)
        return state

    def _full(self, inputs: np.ndarray) -> np.ndarray:
        return self.map.to_joints(inputs, self._virtual_sp)

    # --- incoming ------------------------------------------------------------------------------
    def _check_goal(self, msg: Any, what: str) -> np.ndarray | None:
        n = len(self._names)
        if len(msg.position) != n:
            self._say(
                "warning",
                f"{self.name}: {what}, expected {n} joints, got {len(msg.position)}",
                True,
            )
            return None
        if msg.name and list(msg.name) != self._names:
            self._say(
                "warning", f"{self.name}: {what}, unexpected joint names {list(msg.name)}", True
            )
            return None
        q = np.asarray(msg.position, dtype=float)
        if not np.all(np.isfinite(q)):
            self._say("warning", f"{self.name}: {what}, non-finite position", True)
            return None
        if not self.effective_state().ready and not (what == "move_jp" and self._homed_enabled()):
            self.counters["ignored"] += 1
            self._say("warning", f"{self.name}: {what}, arm not ready", True)
            return None
        return np.clip(q, self.map.lower, self.map.upper)

    def _homed_enabled(self) -> bool:
        s = self.effective_state()
        return s.state is ArmState.ENABLED and s.is_homed

    def _on_servo_jp(self, msg: Any) -> None:
        self.counters["servo_jp"] += 1
        q = self._check_goal(msg, "servo_jp")
        if q is None:
            return
        with self._lock:
            measured = self._full(self.arm.measured_js().position)
            excess = np.abs(q - measured) > self.map.tolerance
            if np.any(excess):
                self._tracking_fault(excess)
                return
            self._virtual_sp = np.where(self.map.driven, self._virtual_sp, q)
            self.arm.servo_jp(self._inputs(q))

    def _inputs(self, q: np.ndarray) -> np.ndarray:
        u = self.map.to_inputs(q)
        if not np.allclose(self.map.matrix @ u, np.where(self.map.driven, q, 0.0), atol=1e-9):
            self._say("warning", f"{self.name}: paired joints differ; using their mean", True)
        return u

    def _tracking_fault(self, excess: np.ndarray) -> None:
        self.counters["faults"] += 1
        self._overlay = ArmState.FAULT
        self.arm.disable()  # the PID disables itself
        mask = "".join("1" if e else "0" for e in excess)
        self._say(
            "error", f"{self.name}: received [{self.name}_PID: tracking error, mask ({mask})]"
        )

    def _on_move_jp(self, msg: Any) -> None:
        q = self._check_goal(msg, "move_jp")
        if q is None:
            return
        with self._lock:
            self._virtual_sp = np.where(self.map.driven, self._virtual_sp, q)
            try:
                handle = self.arm.move_jp(self._inputs(q))
            except ArmFault as exc:
                self._say("warning", f"{self.name}: move_jp, {exc}", True)
                return

        def watch() -> None:
            reached = handle.wait(timeout_s=120.0)
            self._pubs["goal_reached"].publish(self._msg["bool"](data=bool(reached)))

        threading.Thread(target=watch, name=f"{self.name}-move", daemon=True).start()

    def _command_loop(self) -> None:
        while not self._stop.is_set():
            command = self._commands.get()
            if command is None:
                return
            try:
                self._state_command(command.strip().lower())
            except ArmFault as exc:
                self._say("warning", f"{self.name}: {command}, {exc}")

    def _state_command(self, command: str) -> None:
        if command == "enable":
            self._overlay = None
            self._call(self.arm.enable)
        elif command == "disable":
            self._overlay = None
            self._call(self.arm.disable)
        elif command == "home":
            if self._overlay is ArmState.FAULT:
                raise ArmFault("arm in FAULT, enable first")
            self.arm.home()  # blocking: not under the lock, the arm stays readable meanwhile
        elif command == "pause" and self._overlay is None:
            self._call(self.arm.hold)
            self._overlay = ArmState.PAUSED
        elif command == "resume" and self._overlay is ArmState.PAUSED:
            self._overlay = None
        else:
            self._say("warning", f"{self.name}: state_command, invalid command '{command}'")

    # --- outgoing ------------------------------------------------------------------------------
    def _publish_loop(self) -> None:
        period = 1.0 / self.config.rate_hz
        next_t = time.monotonic()
        seq = 0
        while not self._stop.is_set() and not self._rospy.is_shutdown():
            try:
                self._publish_once(seq)
            except self._rospy.ROSException:
                return  # rospy is shutting down (interpreter exit)
            except Exception as exc:  # keep publishing; a dead PSM node would look like a stall
                self._say("error", f"{self.name}: simulator error: {exc!r}", True)
            seq += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -5 * period:  # fell far behind (machine stalled): do not burst
                next_t = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def _publish_once(self, seq: int) -> None:
        with self._lock:
            measured = self._full(self.arm.measured_js().position)
            setpoint = self._full(self.arm.setpoint_js().position)
            events = self.arm.drain_events()
            state = self.effective_state()
        stamp = self._rospy.Time.now()
        for topic, q in (("measured_js", measured), ("setpoint_js", setpoint)):
            msg = self._msg["js"](name=self._names, position=q.tolist())
            msg.header.stamp, msg.header.seq = stamp, seq
            self._pubs[topic].publish(msg)
        self.counters["published"] += 1
        if state != self._published_state:
            msg = self._msg["state"](
                state=state.state.value, is_homed=state.is_homed, is_busy=state.is_busy
            )
            msg.header.stamp = stamp
            self._pubs["operating_state"].publish(msg)
            self._published_state = state
        for event in events:
            level = event.level if event.level in ("error", "warning") else "status"
            text = (
                event.message
                if event.message.startswith(f"{self.name}:")
                else f"{self.name}: {event.message}"
            )
            self._say(level, text, level == "warning")

    def close(self) -> None:
        """Stop publishing and unregister every topic; idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._commands.put(None)
        for t in self._threads:
            t.join(timeout=2.0)
        for handle in [*self._subs, *self._pubs.values()]:
            handle.unregister()
