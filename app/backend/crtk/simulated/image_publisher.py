"""Publish a :class:`~app.interfaces.camera.Camera` as ROS image topics (image_transport layout).

``<topic>`` carries ``sensor_msgs/Image`` (rgb8) and ``<topic>/compressed`` a JPEG
``sensor_msgs/CompressedImage``; each is encoded only while someone subscribes. Frames that
arrive as JPEG are passed through without re-encoding.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Literal

from app.backend.crtk._rospy import ensure_node
from app.backend.crtk.image_codec import encode_jpeg
from app.backend.crtk.msgconv import message_class
from app.interfaces.camera import Camera, Frame


@dataclasses.dataclass(frozen=True)
class ImagePublisherConfig:
    """Topic, formats and rate of the published camera."""

    topic: str = "/dvrk_sim/camera/image_raw"
    """Raw topic; the JPEG one is ``<topic>/compressed``."""
    formats: Literal["both", "raw", "compressed"] = "both"
    """Which topics to offer."""
    rate_hz: float = 25.0
    """Polling rate of the camera, Hz (the paper's camera ran at 25 Hz)."""
    jpeg_quality: int = 90
    """JPEG quality, 1-100."""
    frame_id: str = "camera"
    """``header.frame_id`` of the images."""


class ImagePublisher:
    """Poll ``camera`` at ``rate_hz`` and publish each new frame.

    Args:
        camera: The source.
        config: Topic and formats.
        master: ROS master URI (None: ``$ROS_MASTER_URI``).
    """

    def __init__(
        self,
        camera: Camera,
        config: ImagePublisherConfig | None = None,
        *,
        master: str | None = None,
    ):
        self.config = c = config or ImagePublisherConfig()
        self.camera = camera
        rospy = self._rospy = ensure_node("dvrk_sim", master)
        self._raw_cls = message_class("sensor_msgs/Image")
        self._jpeg_cls = message_class("sensor_msgs/CompressedImage")
        self._raw = (
            rospy.Publisher(c.topic, self._raw_cls, queue_size=2)
            if c.formats != "compressed"
            else None
        )
        self._jpeg = (
            rospy.Publisher(c.topic.rstrip("/") + "/compressed", self._jpeg_cls, queue_size=2)
            if c.formats != "raw"
            else None
        )
        self.published = 0
        """Frames published (on either topic)."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="image-publisher", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        period = 1.0 / self.config.rate_hz
        while not self._stop.is_set():
            t0 = time.monotonic()
            frame = self.camera.read()
            if frame is not None:
                self.publish(frame)
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def publish(self, frame: Frame) -> None:
        """Publish one frame to the topics that have subscribers."""
        stamp = self._rospy.Time.now()
        sent = False
        if self._raw is not None and self._raw.get_num_connections() > 0:
            h, w = frame.image.shape[:2]
            msg = self._raw_cls(
                height=h,
                width=w,
                encoding="rgb8",
                is_bigendian=0,
                step=3 * w,
                data=frame.image.tobytes(),
            )
            msg.header.stamp, msg.header.frame_id = stamp, self.config.frame_id
            self._raw.publish(msg)
            sent = True
        if self._jpeg is not None and self._jpeg.get_num_connections() > 0:
            data = frame.jpeg or encode_jpeg(frame.image, self.config.jpeg_quality)
            msg = self._jpeg_cls(format="jpeg", data=data)
            msg.header.stamp, msg.header.frame_id = stamp, self.config.frame_id
            self._jpeg.publish(msg)
            sent = True
        self.published += int(sent)

    def close(self) -> None:
        """Stop and unregister; idempotent (the camera is left to its owner)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        for pub in (self._raw, self._jpeg):
            if pub is not None:
                pub.unregister()
