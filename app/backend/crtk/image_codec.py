"""``sensor_msgs/Image`` and ``CompressedImage`` dicts <-> ``(H, W, 3) uint8`` RGB arrays."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.backend.crtk.msgconv import decode_bytes

#: Encodings of ``sensor_msgs/Image`` we read: channels and whether they are BGR-ordered.
_ENCODINGS = {
    "rgb8": (3, False),
    "bgr8": (3, True),
    "rgba8": (4, False),
    "bgra8": (4, True),
    "mono8": (1, False),
}

JPEG_MAGIC = b"\xff\xd8"


def decode_raw(msg: dict[str, Any]) -> np.ndarray:
    """A ``sensor_msgs/Image`` dict -> RGB array.

    Raises:
        ValueError: unsupported encoding or inconsistent size/step.
    """
    encoding = str(msg.get("encoding", "")).lower()
    if encoding not in _ENCODINGS:
        raise ValueError(
            f"unsupported image encoding {encoding!r}; expected one of {sorted(_ENCODINGS)}"
        )
    channels, bgr = _ENCODINGS[encoding]
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg["step"])
    data = np.frombuffer(decode_bytes(msg["data"]), dtype=np.uint8)
    if step < w * channels or data.size < h * step:
        raise ValueError(f"image data of {data.size} bytes does not hold {h} rows of step {step}")
    rows = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if channels == 1:
        return np.repeat(rows, 3, axis=2)
    rgb = rows[:, :, :3]
    return np.ascontiguousarray(rgb[:, :, ::-1] if bgr else rgb)


def decode_compressed(msg: dict[str, Any]) -> tuple[np.ndarray, bytes | None]:
    """A ``sensor_msgs/CompressedImage`` dict -> (RGB array, the JPEG bytes if it was a JPEG).

    Raises:
        ValueError: when the data cannot be decoded.
    """
    import cv2

    data = decode_bytes(msg["data"])
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(
            f"cannot decode compressed image (format {msg.get('format')!r}, {len(data)} bytes)"
        )
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (data if data.startswith(JPEG_MAGIC) else None)


def encode_jpeg(rgb: np.ndarray, quality: int = 90) -> bytes:
    """RGB array -> JPEG bytes."""
    import cv2

    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()
