"""Camera sources for real video: OpenCV ``VideoCapture`` and replay of given frames.

Both implement :class:`app.interfaces.camera.Camera`. (The ROS image-topic camera lives with the
CRTK bridge in :mod:`app.backend.crtk`.)
"""

from __future__ import annotations

from app.backend.cameras.events import CameraError as CameraError
from app.backend.cameras.events import CameraEvent as CameraEvent
from app.backend.cameras.opencv import OpenCVCamera as OpenCVCamera
from app.backend.cameras.opencv import OpenCVCameraConfig as OpenCVCameraConfig
from app.backend.cameras.replay import ReplayCamera as ReplayCamera

__all__ = ["CameraError", "CameraEvent", "OpenCVCamera", "OpenCVCameraConfig", "ReplayCamera"]
