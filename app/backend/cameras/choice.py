"""What ``--camera`` means: the simulator's camera, a ROS image topic, or an OpenCV source.

* ``sim``: the simulator's rendered endoscope (``--arm sim`` only);
* ``ros`` or ``ros:<topic>``: a ROS image topic (``sensor_msgs/Image`` or ``CompressedImage``)
  over the CRTK bridge's transport (``--arm crtk``; bare ``ros`` takes ``--crtk.camera-topic``);
* ``opencv:<spec>``: anything ``cv2.VideoCapture`` opens: a device index (``opencv:0``), a
  device path (``opencv:/dev/video2``), a video file (``opencv:clip.mp4``) or a stream URL
  (``opencv:rtsp://host/stream``, ``opencv:http://host/mjpg``).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

from app.backend.cameras.events import CameraError

CameraKind = Literal["sim", "ros", "opencv"]
"""Where frames come from."""

CAMERA_HELP = "sim | ros[:<topic>] | opencv:<device index | path | video file | URL>"
"""The accepted forms, for messages."""


class CameraChoice(NamedTuple):
    """A parsed ``--camera`` value."""

    kind: CameraKind
    """``sim``, ``ros`` or ``opencv``."""
    target: str
    """ROS topic (empty: the session's default topic) or OpenCV source; empty for ``sim``."""

    @property
    def label(self) -> str:
        """Short text for the GUI and messages, e.g. ``"opencv:clip.mp4"``."""
        return f"{self.kind}:{self.target}" if self.target else self.kind


def parse_camera(text: str) -> CameraChoice:
    """Parse a ``--camera`` value; raises :class:`CameraError` naming it when malformed."""
    raw = text.strip()
    kind, sep, target = raw.partition(":")
    kind = kind.lower()
    if kind == "sim" and not target:
        return CameraChoice("sim", "")
    if kind == "ros":
        if sep and not target.startswith("/"):
            raise CameraError(f"--camera {text!r}: a ROS topic starts with '/' (ros:/ns/image)")
        return CameraChoice("ros", target)
    if kind == "opencv":
        if not target.strip():
            raise CameraError(f"--camera {text!r}: give the source after 'opencv:' ({CAMERA_HELP})")
        return CameraChoice("opencv", target.strip())
    raise CameraError(f"--camera must be {CAMERA_HELP}; got {text!r}")
