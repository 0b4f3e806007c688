"""``RosImageCamera``: the :class:`~app.interfaces.camera.Camera` protocol on a ROS image topic.

Reads ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) or ``sensor_msgs/CompressedImage``
(JPEG, PNG), e.g. the ECM's endoscope or ``ddpmi dvrk-sim``'s camera, over either transport.
Only the newest message is kept and it is decoded when read (dropped frames cost nothing).
The frame's stamp is the message's header stamp; JPEG bytes are passed through in
:attr:`~app.interfaces.camera.Frame.jpeg` so that recording and display need not re-encode.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any, Literal

from app.backend.crtk import transport as tp
from app.backend.crtk.image_codec import decode_compressed, decode_raw
from app.backend.crtk.msgconv import stamp_from_dict
from app.interfaces.camera import Frame


@dataclasses.dataclass(frozen=True)
class RosImageCameraConfig:
    """Which image topic to read and how to reach it."""

    topic: str = "/dvrk_sim/camera/image_raw/compressed"
    """Image topic; a name ending in ``/compressed`` is a ``CompressedImage`` (``kind=auto``)."""
    kind: Literal["auto", "raw", "compressed"] = "auto"
    """Message type: ``raw`` (``sensor_msgs/Image``), ``compressed`` or from the topic name."""
    transport: Literal["ros1", "rosbridge"] = "ros1"
    """``ros1`` (rospy) or ``rosbridge`` (roslibpy)."""
    ros_master_uri: str | None = None
    """ROS 1 master; None uses ``$ROS_MASTER_URI``."""
    rosbridge_url: str = "ws://127.0.0.1:9090"
    """rosbridge server."""
    ros_version: Literal[1, 2] = 1
    """ROS version behind rosbridge."""
    first_frame_timeout_s: float = 5.0
    """Wait this long (s) for the first image when opening."""

    @property
    def msg_type(self) -> str:
        """The ROS message type read."""
        compressed = self.kind == "compressed" or (
            self.kind == "auto" and self.topic.rstrip("/").endswith("/compressed")
        )
        return tp.COMPRESSED_IMAGE if compressed else tp.IMAGE


class RosImageCamera:
    """Frames from a ROS image topic.

    Args:
        config: Topic and transport.
        transport: An open transport to share (not closed by :meth:`close`); None opens one.

    Raises:
        RuntimeError: when no decodable image arrives within ``first_frame_timeout_s``.
    """

    def __init__(
        self, config: RosImageCameraConfig | None = None, *, transport: tp.Transport | None = None
    ):
        self.config = c = config or RosImageCameraConfig()
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._latest: tuple[dict[str, Any], int] | None = None
        self._count = 0
        self._read_index = -1
        self._resolution: tuple[int, int] | None = None
        self._owns = transport is None
        self._transport = transport or tp.make_transport(
            c.transport,
            ros_master_uri=c.ros_master_uri,
            rosbridge_url=c.rosbridge_url,
            ros_version=c.ros_version,
        )
        self._sub = self._transport.subscribe(c.topic, c.msg_type, self._on_message, queue_length=1)
        try:
            deadline = time.monotonic() + c.first_frame_timeout_s
            while self._resolution is None:
                with self._arrived:
                    self._arrived.wait_for(
                        lambda: self._count > 0, timeout=max(0.0, deadline - time.monotonic())
                    )
                if self._count == 0 or time.monotonic() > deadline:
                    raise RuntimeError(
                        f"no image on {c.topic} ({c.msg_type}) within {c.first_frame_timeout_s:g} s "
                        f"over {self._transport.name}; check the topic with `rostopic hz {c.topic}`"
                    )
                first = self._peek()
                if first is not None:
                    self._resolution = (first.image.shape[1], first.image.shape[0])
        except BaseException:
            self.close()
            raise

    def _on_message(self, msg: dict[str, Any]) -> None:
        with self._arrived:
            self._latest = (msg, self._count)
            self._count += 1
            self._arrived.notify_all()

    def _decode(self, msg: dict[str, Any], index: int) -> Frame:
        stamp = stamp_from_dict(msg.get("header", {}).get("stamp", 0))
        if self.config.msg_type == tp.COMPRESSED_IMAGE:
            image, jpeg = decode_compressed(msg)
        else:
            image, jpeg = decode_raw(msg), None
        return Frame(image=image, stamp_s=stamp, index=index, jpeg=jpeg)

    def _peek(self) -> Frame | None:
        with self._lock:
            latest = self._latest
        if latest is None:
            return None
        try:
            return self._decode(*latest)
        except ValueError:
            return None

    @property
    def resolution(self) -> tuple[int, int]:
        assert self._resolution is not None
        return self._resolution

    @property
    def frames_received(self) -> int:
        """Messages received since opening (dropped ones included)."""
        return self._count

    def read(self) -> Frame | None:
        """The newest frame if it is newer than the last one read, else None.

        Raises:
            ValueError: when the newest message cannot be decoded (bad encoding or data).
        """
        with self._lock:
            latest = self._latest
            if latest is None or latest[1] <= self._read_index:
                return None
            self._read_index = latest[1]
        frame = self._decode(*latest)
        self._resolution = (frame.image.shape[1], frame.image.shape[0])
        return frame

    def close(self) -> None:
        sub, self._sub = getattr(self, "_sub", None), None
        if sub is not None:
            sub.close()
        if self._owns and getattr(self, "_transport", None) is not None:
            self._transport.close()
            self._owns = False
