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
