"""A simulated dVRK PSM on ROS 1: any :class:`~app.interfaces.arm.Arm` behind the CRTK topics.

The node serves the ROS interface of a dVRK 2.4 PSM (topic names, types, naming style, rates and
message texts; docs/dvrk.md lists what it does not serve), so that the official ``dvrk_python``
client (``dvrk.psm``) connects and drives it:

* published at ``rate_hz``: ``measured_js`` / ``setpoint_js`` (all ``N`` joints, with velocity
  and effort), ``measured_cp`` / ``setpoint_cp`` and ``local/*_cp`` (tooltip in the RCM frame),
  ``measured_cv``, ``spatial/`` and ``body/`` ``measured_cf`` and ``jacobian``,
  ``jaw/measured_js`` / ``jaw/setpoint_js``;
* latched, on change: ``operating_state``, ``error`` / ``warning`` / ``status``,
  ``trajectory_j/ratio``; ``goal_reached`` at the end of every move;
* commands: ``state_command`` (enable, disable, home, unhome, pause, resume), ``servo_jp``,
  ``servo_jr``, ``servo_jf``, ``servo_cp``, ``move_jp``, ``move_jr``, ``move_cp``, ``hold``, ``free``,
  ``spatial/servo_cf``, ``body/servo_cf``, ``jaw/servo_jp``, ``jaw/move_jp``, ``jaw/servo_jf``,
  ``trajectory_j/set_ratio``, ``emulate_tool_present``, ``use_gravity_compensation``,
  ``body/set_cf_orientation_absolute``;
* services ``forward_kinematics``, ``inverse_kinematics`` and their ``local/`` twins.

Joint-level behaviour (trajectories, jaw, the PID's tracking-error fault) is :mod:`.psm_motion`'s;
kinematics :mod:`.psm_kinematics`'s. Like the dVRK, a command is ignored with a throttled warning
(``"PSM1: servo_jp, arm not ready"``) unless the arm is ENABLED and homed. The camera, if any,
is published by :mod:`.image_publisher`.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from app.backend.crtk._rospy import ensure_node
from app.backend.crtk.jointmap import JointMap, load_joint_map
from app.backend.crtk.msgconv import message_class
from app.backend.crtk.simulated.psm_kinematics import psm_kinematics
from app.backend.crtk.simulated.psm_motion import PsmMotion, Refused, joint_limits
from app.backend.crtk.simulated.psm_publisher import PsmPublisher
from app.interfaces.arm import Arm, ArmFault, OperatingState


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
    """Rate of the joint and Cartesian state topics, Hz (the dVRK's default ``-p 0.01``)."""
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
        self.kinematics = psm_kinematics(jm.names(), *joint_limits(jm, arm))
        self.motion = PsmMotion(
            arm, jm, self.kinematics, period_s=1.0 / c.rate_hz, on_fault=self._report_fault
        )
        self.settings = {"tool_present": False, "gravity_compensation": False, "cf_absolute": False}
        """Flags set by ``emulate_tool_present``, ``use_gravity_compensation``,
        ``body/set_cf_orientation_absolute`` (recorded; the simulation has no dynamics)."""
        self._last_warn: dict[str, float] = {}
        self._commands: queue.Queue[str | None] = queue.Queue()
        self._stop = threading.Event()
        self.counters = {"servo_jp": 0, "ignored": 0, "faults": 0, "published": 0}
        """Messages handled, ignored, tracking faults raised, joint-state pairs published."""
        rospy = self._rospy = ensure_node("dvrk_sim", master)
        self.out = PsmPublisher(
            rospy, self._ns, self.name, self._names, self.kinematics, c.operating_state_type
        )
        msg = {
            t: message_class(t)
            for t in (
                "sensor_msgs/JointState",
                "std_msgs/Empty",
                "std_msgs/Bool",
                "std_msgs/Float64",
                "geometry_msgs/PoseStamped",
                "geometry_msgs/WrenchStamped",
                "crtk_msgs/StringStamped",
            )
        }
        js, pose, wrench = (
            msg["sensor_msgs/JointState"],
            msg["geometry_msgs/PoseStamped"],
            msg["geometry_msgs/WrenchStamped"],
        )
        m = self.motion
        handlers: list[tuple[str, type, Callable[[Any], Any]]] = [
            (
                "state_command",
                msg["crtk_msgs/StringStamped"],
                lambda x: self._commands.put(x.string),
            ),
            ("servo_jp", js, self._on_servo_jp),
            (
                "servo_jr",
                js,
                lambda x: m.servo_jr(self._joints(x, "servo_jr")),
            ),
            ("servo_jf", js, lambda x: m.servo_jf(self._efforts(x, "servo_jf"))),
            ("move_jp", js, lambda x: self._move(m.move_jp, self._joints(x, "move_jp"))),
            ("move_jr", js, lambda x: self._move(m.move_jr, self._joints(x, "move_jr"))),
            ("servo_cp", pose, lambda x: m.servo_cp(self._pose(x))),
            ("move_cp", pose, lambda x: self._move(m.move_cp, self._pose(x))),
            ("spatial/servo_cf", wrench, lambda x: m.servo_cf(self._wrench(x), body=False)),
            ("body/servo_cf", wrench, lambda x: m.servo_cf(self._wrench(x), body=True)),
            ("hold", msg["std_msgs/Empty"], lambda _x: m.hold()),
            (
                "free",
                msg["std_msgs/Empty"],
                lambda _x: m.servo_jf(np.zeros(len(self._names)), "free"),
            ),
            ("jaw/servo_jp", js, lambda x: m.jaw_servo_jp(self._jaw(x, "jaw/servo_jp"))),
            ("jaw/move_jp", js, lambda x: self._move(m.jaw_move_jp, self._jaw(x, "jaw/move_jp"))),
            ("jaw/servo_jf", js, lambda x: m.jaw_servo_jf(self._jaw(x, "jaw/servo_jf", "effort"))),
            ("trajectory_j/set_ratio", msg["std_msgs/Float64"], self._on_ratio),
            ("emulate_tool_present", msg["std_msgs/Bool"], lambda x: self._flag("tool_present", x)),
            (
                "use_gravity_compensation",
                msg["std_msgs/Bool"],
                lambda x: self._flag("gravity_compensation", x),
            ),
            (
                "body/set_cf_orientation_absolute",
                msg["std_msgs/Bool"],
                lambda x: self._flag("cf_absolute", x),
            ),
        ]
        self._subs = [
            rospy.Subscriber(f"{self._ns}/{topic}", cls, self._guarded(topic, fn))
            for topic, cls, fn in handlers
        ]
        self._services = self.out.serve_kinematics(self.motion)
        self._threads = [
            threading.Thread(target=self._publish_loop, name=f"{self.name}-publish", daemon=True),
            threading.Thread(target=self._command_loop, name=f"{self.name}-commands", daemon=True),
        ]
        for t in self._threads:
            t.start()
        self.out.ratio(self.motion.ratio)
        tool = self.kinematics.tool if self.kinematics else "no tool kinematics"
        self._say("status", f"{self.name}: simulated PSM ready ({jm.description}; {tool})")

    # --- helpers -------------------------------------------------------------------------------
    def _say(self, level: str, text: str, throttle: bool = False) -> None:
        if throttle:
            key, now = f"{level}:{text}", time.monotonic()  # repeats of one text are throttled
            if now - self._last_warn.get(key, -1e9) < self.config.warning_every_s:
                return
            self._last_warn[key] = now
        self.out.say(level, text)

    def _guarded(self, topic: str, fn: Callable[[Any], Any]) -> Callable[[Any], None]:
        """A subscriber callback that turns refusals and bad messages into dVRK warnings."""

        def callback(msg: Any) -> None:
            try:
                fn(msg)
            except Refused as exc:
                if "not ready" in str(exc):
                    self.counters["ignored"] += 1
                self._say("warning", f"{self.name}: {exc}", True)
            except ValueError as exc:
                self._say("warning", f"{self.name}: {topic}, {exc}", True)
            except ArmFault as exc:
                self._say("warning", f"{self.name}: {topic}, {exc}", True)
            self.publish_state()

        return callback

    def effective_state(self) -> OperatingState:
        """The state the node publishes."""
        return self.motion.state()

    def publish_state(self) -> None:
        """Publish ``operating_state`` now if it changed (moves flag busy at once)."""
        self.out.state(self.motion.state)

    # --- incoming ------------------------------------------------------------------------------
    def _joints(self, msg: Any, what: str) -> np.ndarray:
        if msg.name and list(msg.name) != self._names:
            raise Refused(f"{what}, unexpected joint names {list(msg.name)}")
        return self.motion.check_size(msg.position, what)

    def _efforts(self, msg: Any, what: str) -> np.ndarray:
        return self.motion.check_size(msg.effort, what)

    def _jaw(self, msg: Any, what: str, field: str = "position") -> float:
        return float(self.motion.check_size(getattr(msg, field), what, 1)[0])

    def _pose(self, msg: Any) -> np.ndarray:
        from app.backend.crtk.simulated.psm_messages import read_pose

        return read_pose(msg.pose)

    def _wrench(self, msg: Any) -> np.ndarray:
        from app.backend.crtk.simulated.psm_messages import read_wrench

        return read_wrench(msg.wrench)

    def _on_servo_jp(self, msg: Any) -> None:
        self.counters["servo_jp"] += 1
        q = self._joints(msg, "servo_jp")
        v = np.asarray(msg.velocity, float) if len(msg.velocity) == len(q) else None
        self.motion.servo_jp(q, v)

    def _report_fault(self, excess: np.ndarray) -> None:
        self.counters["faults"] += 1
        mask = "".join("1" if e else "0" for e in excess)
        self._say(
            "error", f"{self.name}: received [{self.name}_PID: tracking error, mask ({mask})]"
        )

    def _move(self, start: Callable[[Any], None], goal: Any) -> None:
        start(goal)
        self.out.watch_move(self.motion)

    def _on_ratio(self, msg: Any) -> None:
        self.motion.set_ratio(float(msg.data))
        self.out.ratio(self.motion.ratio)

    def _flag(self, key: str, msg: Any) -> None:
        self.settings[key] = bool(msg.data)
        self._say("status", f"{self.name}: {key.replace('_', ' ')} {'on' if msg.data else 'off'}")

    def _command_loop(self) -> None:
        commands = {
            "enable": self.motion.enable,
            "disable": self.motion.disable,
            "home": self.motion.home,
            "unhome": self.motion.unhome,
            "pause": self.motion.pause,
            "resume": self.motion.resume,
        }
        while not self._stop.is_set():
            command = self._commands.get()
            if command is None:
                return
            fn = commands.get(command.strip().lower())
            try:
                if fn is None:
                    self._say(
                        "warning",
                        f"{self.name}: state_command, invalid command '{command.strip().lower()}'",
                    )
                else:
                    fn()
            except (ArmFault, Refused) as exc:
                self._say("warning", f"{self.name}: {command}, {exc}")
            self.publish_state()

    # --- outgoing ------------------------------------------------------------------------------
    def _publish_loop(self) -> None:
        period = 1.0 / self.config.rate_hz
        next_t = time.monotonic()
        seq = 0
        while not self._stop.is_set() and not self._rospy.is_shutdown():
            try:
                self.out.publish(
                    seq, self.motion.tick(), self.arm.drain_events(), self.motion.state
                )
                self.counters["published"] += 1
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

    def close(self) -> None:
        """Stop publishing and unregister every topic and service; idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._commands.put(None)
        for t in self._threads:
            t.join(timeout=2.0)
        for handle in self._subs:
            handle.unregister()
        for service in self._services:
            service.shutdown()
        self.out.close()
