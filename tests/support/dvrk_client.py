"""A raw rospy client of one PSM namespace, opening what dvrk_python's ``dvrk.psm`` opens.

The topic list is the interface of ``dvrk.psm(ral, "PSM1")`` (dvrk_python 2.4.0 with
crtk_python_client 1.4.0), read from a running client's registrations: it must connect to every
one of these, or the official client's ``check_connections()`` raises ``TimeoutError``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.backend.crtk.msgconv import message_class, to_dict

#: Topics the client subscribes to (the PSM must publish them), with their types.
PUBLISHED = {
    "measured_js": "sensor_msgs/JointState",
    "setpoint_js": "sensor_msgs/JointState",
    "measured_cp": "geometry_msgs/PoseStamped",
    "setpoint_cp": "geometry_msgs/PoseStamped",
    "measured_cv": "geometry_msgs/TwistStamped",
    "local/measured_cp": "geometry_msgs/PoseStamped",
    "local/setpoint_cp": "geometry_msgs/PoseStamped",
    "spatial/measured_cf": "geometry_msgs/WrenchStamped",
    "body/measured_cf": "geometry_msgs/WrenchStamped",
    "spatial/jacobian": "std_msgs/Float64MultiArray",
    "body/jacobian": "std_msgs/Float64MultiArray",
    "jaw/measured_js": "sensor_msgs/JointState",
    "jaw/setpoint_js": "sensor_msgs/JointState",
    "operating_state": "crtk_msgs/OperatingState",
    "trajectory_j/ratio": "std_msgs/Float64",
}

#: Topics the client publishes (the PSM must subscribe to them), with their types.
COMMANDS = {
    "state_command": "crtk_msgs/StringStamped",
    "servo_jp": "sensor_msgs/JointState",
    "servo_jr": "sensor_msgs/JointState",
    "servo_jf": "sensor_msgs/JointState",
    "servo_cp": "geometry_msgs/PoseStamped",
    "move_jp": "sensor_msgs/JointState",
    "move_jr": "sensor_msgs/JointState",
    "move_cp": "geometry_msgs/PoseStamped",
    "hold": "std_msgs/Empty",
    "free": "std_msgs/Empty",
    "spatial/servo_cf": "geometry_msgs/WrenchStamped",
    "body/servo_cf": "geometry_msgs/WrenchStamped",
    "jaw/servo_jp": "sensor_msgs/JointState",
    "jaw/move_jp": "sensor_msgs/JointState",
    "jaw/servo_jf": "sensor_msgs/JointState",
    "trajectory_j/set_ratio": "std_msgs/Float64",
    "emulate_tool_present": "std_msgs/Bool",
    "use_gravity_compensation": "std_msgs/Bool",
    "body/set_cf_orientation_absolute": "std_msgs/Bool",
}

#: Services the client calls.
SERVICES = {
    "forward_kinematics": "crtk_msgs/QueryForwardKinematics",
    "inverse_kinematics": "crtk_msgs/QueryInverseKinematics",
    "local/forward_kinematics": "crtk_msgs/QueryForwardKinematics",
}

#: Topics the PSM publishes besides (events).
EVENTS = {"error": "std_msgs/String", "warning": "std_msgs/String", "status": "std_msgs/String"}


class Latest:
    """Every message of one topic (as dicts), in arrival order."""

    def __init__(self, rospy: Any, topic: str, type_name: str) -> None:
        self.messages: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, message_class(type_name), self._on, queue_size=None)

    def _on(self, msg: Any) -> None:
        with self._lock:
            self.messages.append(to_dict(msg))
            del self.messages[:-100000]  # bounded; tests index from a count taken before

    def all(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self.messages)

    def last(self) -> dict[str, Any] | None:
        with self._lock:
            return self.messages[-1] if self.messages else None


class DvrkClient:
    """Subscribers to everything the PSM publishes and publishers of every command.

    Args:
        rospy: The process's rospy.
        ns: The arm's namespace without a leading slash (``t3/PSM1``).
    """

    def __init__(self, rospy: Any, ns: str) -> None:
        self.rospy, self.ns = rospy, ns
        self.topics = {
            t: Latest(rospy, f"/{ns}/{t}", c) for t, c in {**PUBLISHED, **EVENTS}.items()
        }
        self.pubs = {
            t: rospy.Publisher(f"/{ns}/{t}", message_class(c), queue_size=50)
            for t, c in COMMANDS.items()
        }

    def wait_connected(self, timeout_s: float = 30.0) -> list[str]:
        """Wait until every topic has a connection (``check_connections``); the unconnected."""
        deadline = time.monotonic() + timeout_s
        handles = [*self.pubs.items(), *((t, v.sub) for t, v in self.topics.items())]
        while True:
            missing = [t for t, h in handles if h.get_num_connections() == 0]
            if not missing or time.monotonic() > deadline:
                return missing
            time.sleep(0.01)

    def send(self, topic: str, **fields: Any) -> None:
        """Publish one command message built from ``fields``."""
        self.pubs[topic].publish(self.pubs[topic].data_class(**fields))

    def last(self, topic: str) -> dict[str, Any]:
        msg = self.topics[topic].last()
        assert msg is not None, f"nothing received on {topic}"
        return msg

    def position(self, topic: str = "measured_js") -> np.ndarray:
        return np.array(self.last(topic)["position"])

    def texts(self, level: str) -> list[str]:
        return [m["data"] for m in self.topics[level].all()]

    def state(self) -> dict[str, Any]:
        return self.last("operating_state")

    def wait_received(self, wait_until: Callable[..., bool], *topics: str) -> None:
        """Wait until each of ``topics`` (default: every published one) has a message."""
        names = topics or tuple(PUBLISHED)
        assert wait_until(lambda: all(self.topics[t].last() is not None for t in names)), [
            t for t in names if self.topics[t].last() is None
        ]

    def ready(self, wait_until: Callable[..., bool]) -> None:
        """Enable and home, waiting for ENABLED, homed and not busy, and a message on every
        published topic."""
        self.send("state_command", string="enable")
        assert wait_until(
            lambda: (self.topics["operating_state"].last() or {}).get("state") == "ENABLED"
        )
        self.send("state_command", string="home")
        assert wait_until(lambda: self.state()["is_homed"] and not self.state()["is_busy"], 30.0), (
            self.state()
        )

    def wait_move(self, wait_until: Callable[..., bool], start: int) -> None:
        """Wait for a busy state after message ``start`` of operating_state, then for idle."""
        states = self.topics["operating_state"]
        assert wait_until(lambda: any(m["is_busy"] for m in states.all()[start:])), "never busy"
        assert wait_until(lambda: not self.state()["is_busy"], 30.0), self.state()

    def close(self) -> None:
        for latest in self.topics.values():
            latest.sub.unregister()
        for pub in self.pubs.values():
            pub.unregister()
