"""rosbridge v2 transport with roslibpy (JSON over WebSocket; no ROS on this machine).

Serves a dVRK on ROS 1 or ROS 2 with ``rosbridge_server`` running beside it. roslibpy's
asyncio backend is used by default (its loops can be torn down cleanly; the Twisted reactor
cannot be restarted in a process). Incoming ROS 2 stamps (``sec``/``nanosec``) are read as they
are (:func:`.msgconv.stamp_from_dict` accepts both); outgoing messages are rewritten to the
robot's ROS version.
"""

from __future__ import annotations

import base64
import threading
import urllib.parse
from typing import Any, Literal

from app.backend.crtk._rospy import RosUnavailable
from app.backend.crtk.transport import Callback, Message

#: Longest wait between reconnection attempts after the WebSocket dropped, s.
RECONNECT_MAX_DELAY_S = 2.0


def _ros2_type(msg_type: str) -> str:
    parts = msg_type.strip("/").split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msg_type


def _for_wire(value: Any, ros2: bool) -> Any:
    """Bytes -> base64 text (roslibpy's encoder has no bytes); ROS 1 -> ROS 2 time/header fields."""
    if isinstance(value, bytes | bytearray | memoryview):
        return base64.b64encode(bytes(value)).decode("ascii")
    if isinstance(value, dict):
        if ros2 and set(value) == {"secs", "nsecs"}:
            return {"sec": int(value["secs"]), "nanosec": int(value["nsecs"])}
        out = {k: _for_wire(v, ros2) for k, v in value.items()}
        if ros2 and isinstance(out.get("header"), dict):
            out["header"].pop("seq", None)
        return out
    if isinstance(value, list | tuple):
        return [_for_wire(v, ros2) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


class _BridgePublisher:
    def __init__(self, topic: Any, ros2: bool) -> None:
        self._topic = topic
        self._ros2 = ros2
        self._closed = False
        topic.advertise()

    def publish(self, msg: Message) -> None:
        if not self._closed:
            import roslibpy

            self._topic.publish(roslibpy.Message(_for_wire(msg, self._ros2)))

    def num_subscribers(self) -> None:
        return None  # rosbridge v2 has no acknowledgement of a publisher's connections

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._topic.unadvertise()


class _BridgeSubscription:
    def __init__(self, topic: Any, callback: Callback) -> None:
        self._topic = topic
        self._callback = callback
        self._closed = False
        topic.subscribe(self._on_message)

    def _on_message(self, msg: Any) -> None:
        if not self._closed:
            self._callback(dict(msg))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._topic.unsubscribe()


class RosbridgeTransport:
    """Topics through a rosbridge server at ``url`` (``ws://host:port``).

    Args:
        url: WebSocket URL of the rosbridge server.
        ros_version: ROS version on the server's side (1 or 2).
        connect_timeout_s: How long to wait for the WebSocket, s.
        backend: roslibpy transport backend; ``"asyncio"`` or ``"twisted"`` (one per process).

    Raises:
        RosUnavailable: roslibpy missing or no server answering at ``url``.
    """

    def __init__(
        self,
        url: str = "ws://127.0.0.1:9090",
        *,
        ros_version: Literal[1, 2] = 1,
        connect_timeout_s: float = 5.0,
        backend: Literal["asyncio", "twisted"] = "asyncio",
    ) -> None:
        try:
            import roslibpy
        except ImportError as exc:
            raise RosUnavailable(
                "roslibpy is not installed: pip install 'roslibpy==2.1.0'"
            ) from exc
        parsed = urllib.parse.urlparse(url)
        if parsed.scheme not in ("ws", "wss") or not parsed.hostname:
            raise ValueError(f"rosbridge URL {url!r} is not of the form ws://host:port")
        self.url = url
        self._ros2 = ros_version == 2
        self._lock = threading.Lock()
        self._handles: list[_BridgePublisher | _BridgeSubscription] = []
        self._ros = roslibpy.Ros(
            parsed.hostname,
            parsed.port or 9090,
            is_secure=parsed.scheme == "wss",
            transport=backend,
        )
        # reconnect after a drop within ~2 s (roslibpy backs off up to an hour by default);
        # a class-level setting of the backend's factory, the same for every connection
        type(self._ros.factory).set_max_delay(RECONNECT_MAX_DELAY_S)
        try:
            self._ros.run(timeout=connect_timeout_s)
        except Exception as exc:
            self._ros.factory._stop = True  # stop roslibpy's endless reconnect attempts
            raise RosUnavailable(
                f"no rosbridge server answers at {url} within {connect_timeout_s:g} s. On the robot "
                "side run `roslaunch rosbridge_server rosbridge_websocket.launch` (ROS 1) or "
                "`ros2 launch rosbridge_server rosbridge_websocket_launch.xml` (ROS 2); "
                "for the simulator `ddpmi dvrk-sim --rosbridge-port 9090`."
            ) from exc

    @property
    def name(self) -> str:
        return "rosbridge"

    @property
    def is_connected(self) -> bool:
        """True while the WebSocket is open (roslibpy reconnects by itself after a drop)."""
        return bool(self._ros.is_connected)

    def _topic(self, topic: str, msg_type: str, **kwargs: Any) -> Any:
        import roslibpy

        type_name = _ros2_type(msg_type) if self._ros2 else msg_type
        return roslibpy.Topic(self._ros, topic, type_name, **kwargs)

    def subscribe(
        self, topic: str, msg_type: str, callback: Callback, *, queue_length: int = 1
    ) -> _BridgeSubscription:
        sub = _BridgeSubscription(self._topic(topic, msg_type, queue_length=queue_length), callback)
        with self._lock:
            self._handles.append(sub)
        return sub

    def advertise(self, topic: str, msg_type: str, *, latch: bool = False) -> _BridgePublisher:
        pub = _BridgePublisher(self._topic(topic, msg_type, latch=latch), self._ros2)
        with self._lock:
            self._handles.append(pub)
        return pub

    def close(self) -> None:
        with self._lock:
            handles, self._handles = self._handles, []
        for handle in handles:
            handle.close()
        if self._ros.is_connected:
            try:
                self._ros.close(timeout=2.0)
            except Exception:  # already gone: nothing left to release
                pass
