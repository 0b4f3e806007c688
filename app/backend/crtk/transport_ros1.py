"""ROS 1 transport with rospy (Debian's packages, imported lazily).

This process joins the ROS graph as one anonymous node (:func:`._rospy.ensure_node`); every
subscription converts incoming messages to dicts on rospy's receive thread.
"""

from __future__ import annotations

import threading
from typing import Any

from app.backend.crtk._rospy import ensure_node
from app.backend.crtk.msgconv import from_dict, message_class, to_dict
from app.backend.crtk.transport import Callback, Message


class _Ros1Publisher:
    def __init__(self, rospy: Any, topic: str, msg_type: str, latch: bool) -> None:
        self._cls = message_class(msg_type)
        self._pub = rospy.Publisher(topic, self._cls, queue_size=10, latch=latch)
        self._closed = False

    def publish(self, msg: Message) -> None:
        if not self._closed:
            self._pub.publish(from_dict(self._cls, msg))

    def num_subscribers(self) -> int:
        return int(self._pub.get_num_connections())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._pub.unregister()


class _Ros1Subscription:
    def __init__(
        self, rospy: Any, topic: str, msg_type: str, callback: Callback, queue_length: int
    ) -> None:
        self._callback = callback
        self._closed = False
        self._sub = rospy.Subscriber(
            topic,
            message_class(msg_type),
            self._on_message,
            queue_size=queue_length or None,
            tcp_nodelay=True,
        )

    def _on_message(self, msg: Any) -> None:
        if not self._closed:
            self._callback(to_dict(msg))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sub.unregister()


class Ros1Transport:
    """Topics through rospy on the master at ``master_uri`` (None: ``$ROS_MASTER_URI``)."""

    def __init__(self, master_uri: str | None = None) -> None:
        self._rospy = ensure_node("ddpmi", master_uri)
        self._lock = threading.Lock()
        self._handles: list[_Ros1Publisher | _Ros1Subscription] = []

    @property
    def name(self) -> str:
        return "ros1"

    def subscribe(
        self, topic: str, msg_type: str, callback: Callback, *, queue_length: int = 1
    ) -> _Ros1Subscription:
        sub = _Ros1Subscription(self._rospy, topic, msg_type, callback, queue_length)
        with self._lock:
            self._handles.append(sub)
        return sub

    def advertise(self, topic: str, msg_type: str, *, latch: bool = False) -> _Ros1Publisher:
        pub = _Ros1Publisher(self._rospy, topic, msg_type, latch)
        with self._lock:
            self._handles.append(pub)
        return pub

    def close(self) -> None:
        with self._lock:
            handles, self._handles = self._handles, []
        for handle in handles:
            handle.close()
