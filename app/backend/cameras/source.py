"""What an OpenCV source string means, and opening it with clear errors.

* an ``int`` or a string of digits: a USB / V4L2 device index (``0`` is ``/dev/video0``);
* ``/dev/...``: a device path (capture cards appear as V4L2 devices too);
* a string with ``://`` (``rtsp://``, ``http://``, ``udp://``): a network stream (FFmpeg);
* anything else: a video file path (FFmpeg), which must exist.
"""

from __future__ import annotations

import os
from typing import Literal, NamedTuple

import cv2

from app.backend.cameras.events import CameraError

SourceKind = Literal["device", "file", "stream"]
"""Devices and streams are live (newest frame wins); files have their own clock."""

_APIS = {"any": cv2.CAP_ANY, "ffmpeg": cv2.CAP_FFMPEG, "v4l2": cv2.CAP_V4L2}
"""``api`` names accepted in :class:`~app.backend.cameras.opencv.OpenCVCameraConfig`."""


class Source(NamedTuple):
    """A parsed source."""

    kind: SourceKind
    """Device, file or stream."""
    target: int | str
    """Device index, device path, file path or URL, as passed to ``cv2.VideoCapture``."""
    label: str
    """Short name for messages, e.g. ``"camera 0"`` or ``"video clip.mp4"``."""


def parse_source(source: int | str) -> Source:
    """Classify ``source``; raises :class:`CameraError` for a missing file."""
    if isinstance(source, bool) or not isinstance(source, int | str):
        raise CameraError(f"camera source must be a device index, path or URL, got {source!r}")
    if isinstance(source, int) or source.strip().isdigit():
        index = int(source)
        if index < 0:
            raise CameraError(f"camera device index must be >= 0, got {index}")
        return Source("device", index, f"camera {index}")
    if source.startswith("/dev/"):
        return Source("device", source, f"camera {source}")
    if "://" in source and not source.startswith("file://"):
        return Source("stream", source, f"stream {source}")
    path = source.removeprefix("file://")
    if not os.path.isfile(path):
        why = "is a directory" if os.path.isdir(path) else "does not exist"
        raise CameraError(f"video file {path!r} {why}")
    return Source("file", path, f"video {os.path.basename(path)}")


def open_capture(
    source: Source,
    *,
    api: str,
    open_timeout_s: float,
    read_timeout_s: float,
    width: int | None = None,
    height: int | None = None,
    fps: float | None = None,
    fourcc: str | None = None,
) -> cv2.VideoCapture:
    """An opened ``cv2.VideoCapture``; raises :class:`CameraError` saying why not.

    Timeouts are passed to FFmpeg sources at open time (FFmpeg honours them). A backend
    bails out on open parameters it does not support (checked for FFmpeg), and V4L2's
    support varies by version, so devices get the read timeout afterwards by a
    best-effort ``set`` instead. ``width``, ``height``, ``fps`` and ``fourcc`` (e.g.
    ``"MJPG"``, which many USB cameras need for full resolution at full rate) are requests
    to a device.
    """
    if api not in _APIS:
        raise CameraError(f"camera api must be one of {sorted(_APIS)}, got {api!r}")
    timeouts = [
        cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
        int(open_timeout_s * 1000),
        cv2.CAP_PROP_READ_TIMEOUT_MSEC,
        int(read_timeout_s * 1000),
    ]
    if source.kind == "device":
        cap = cv2.VideoCapture(source.target, _APIS[api])
    else:
        cap = cv2.VideoCapture(source.target, _APIS["ffmpeg" if api == "any" else api], timeouts)
    if not cap.isOpened():
        cap.release()
        raise CameraError(_open_failure(source, open_timeout_s))
    if source.kind == "device":
        cap.set(cv2.CAP_PROP_READ_TIMEOUT_MSEC, timeouts[3])  # ignored where unsupported
        if fourcc:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*fourcc[:4].ljust(4)))
        if width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if fps:
            cap.set(cv2.CAP_PROP_FPS, fps)
    return cap


def _open_failure(source: Source, open_timeout_s: float) -> str:
    if source.kind == "device":
        return (
            f"cannot open {source.label}: no such device, in use by another program, or no "
            "permission (check `ls -l /dev/video*` and membership of the 'video' group)"
        )
    if source.kind == "stream":
        return f"cannot open {source.label} within {open_timeout_s:g} s (unreachable or not video)"
    return f"cannot decode {source.label} ({source.target}): not a video or an unsupported codec"
