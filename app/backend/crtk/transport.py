"""The transport seam: topics in and out, messages as dicts (:mod:`app.backend.crtk.msgconv`).

The bridge, the camera and the smoke test only see these Protocols; one module per transport
implements them (:mod:`.transport_ros1` with rospy, :mod:`.transport_rosbridge` with roslibpy).
Callbacks run on the transport's own threads and must return quickly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, Protocol

#: ROS 1 type names of the topics the bridge uses.
JOINT_STATE = "sensor_msgs/JointState"
IMAGE = "sensor_msgs/Image"
COMPRESSED_IMAGE = "sensor_msgs/CompressedImage"
STRING = "std_msgs/String"
BOOL = "std_msgs/Bool"
EMPTY = "std_msgs/Empty"
OPERATING_STATE = "crtk_msgs/OperatingState"
STRING_STAMPED = "crtk_msgs/StringStamped"

Message = dict[str, Any]
Callback = Callable[[Message], None]
TransportKind = Literal["ros1", "rosbridge"]


class Publisher(Protocol):
    """An advertised topic."""

    def publish(self, msg: Message) -> None:
        """Send one message (dict form)."""
        ...

    def num_subscribers(self) -> int | None:
        """Subscribers connected to this publisher, or None when the transport cannot tell."""
        ...

    def close(self) -> None:
        """Unadvertise; idempotent."""
        ...


class Subscription(Protocol):
    """A subscribed topic."""

    def close(self) -> None:
        """Unsubscribe; idempotent."""
        ...


class Transport(Protocol):
    """Publish/subscribe to ROS topics on some middleware."""

    @property
    def name(self) -> str:
        """``"ros1"`` or ``"rosbridge"`` (for reports and events)."""
        ...

    def subscribe(
        self, topic: str, msg_type: str, callback: Callback, *, queue_length: int = 1
    ) -> Subscription:
        """Deliver messages on ``topic`` (of ``msg_type``) to ``callback``.

        ``queue_length`` messages are kept when the callback falls behind (older ones are
        dropped: right for state streams); 0 keeps all (events such as ``error``).
        """
        ...

    def advertise(self, topic: str, msg_type: str, *, latch: bool = False) -> Publisher:
        """Register as a publisher of ``topic``; ``latch`` keeps the last message for late joiners."""
        ...

    def close(self) -> None:
        """Close every publisher and subscription and the connection; idempotent."""
        ...


def make_transport(
    kind: TransportKind,
    *,
    ros_master_uri: str | None = None,
    rosbridge_url: str = "ws://127.0.0.1:9090",
    ros_version: Literal[1, 2] = 1,
    connect_timeout_s: float = 5.0,
) -> Transport:
    """Open a transport of ``kind`` (imports its middleware only now).

    Args:
        kind: ``"ros1"`` (rospy, this process joins the ROS graph as a node) or ``"rosbridge"``
            (roslibpy over WebSocket to a rosbridge server; no ROS needed on this machine).
        ros_master_uri: ROS 1 master (``"ros1"``); None uses ``$ROS_MASTER_URI``.
        rosbridge_url: ``ws://host:port`` of the rosbridge server (``"rosbridge"``).
        ros_version: ROS version on the robot side of rosbridge (time fields and type names).
        connect_timeout_s: How long to wait for the connection, s.

    Raises:
        RosUnavailable: the middleware is missing or the master/server does not answer.
    """
    if kind == "ros1":
        from app.backend.crtk.transport_ros1 import Ros1Transport

        return Ros1Transport(ros_master_uri)
    if kind == "rosbridge":
        from app.backend.crtk.transport_rosbridge import RosbridgeTransport

        return RosbridgeTransport(
            rosbridge_url, ros_version=ros_version, connect_timeout_s=connect_timeout_s
        )
    raise ValueError(f"unknown transport {kind!r}; expected 'ros1' or 'rosbridge'")
