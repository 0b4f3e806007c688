"""Camera encoders for the log: H.264 Annex-B packets (PyAV/libx264) and JPEG (OpenCV).

H.264 is set up as Rerun's ``VideoStream`` requires: no B-frames, one packet per frame
(``tune=zerolatency``) and a keyframe every ``keyframe_interval`` frames (``scenecut=0``,
otherwise x264 puts keyframes on noisy frames).
"""

from __future__ import annotations

from fractions import Fraction
from typing import NamedTuple

import cv2
import numpy as np


class Packet(NamedTuple):
    """One encoded H.264 sample."""

    data: bytes
    """Annex-B bytes."""
    is_keyframe: bool
    """True for an IDR frame (decoding can start here)."""


def encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    """JPEG of an ``(H, W, 3) uint8`` RGB image."""
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise ValueError(f"JPEG encoding failed for an image of shape {rgb.shape}")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB from JPEG bytes."""
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("not a decodable JPEG image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class H264Encoder:
    """Encodes RGB frames of one size into H.264 packets, one per frame."""

    def __init__(
        self, width: int, height: int, *, fps: int = 25, crf: int = 23, keyframe_interval: int = 25
    ) -> None:
        """Open libx264 for ``width x height`` px (odd sizes are cropped to even)."""
        import av

        self.width, self.height = width - width % 2, height - height % 2
        ctx = av.CodecContext.create("libx264", "w")
        ctx.width, ctx.height, ctx.pix_fmt = self.width, self.height, "yuv420p"
        ctx.time_base, ctx.framerate = Fraction(1, fps), Fraction(fps, 1)
        ctx.max_b_frames = 0
        k = int(keyframe_interval)
        ctx.options = {
            "tune": "zerolatency",
            "preset": "veryfast",
            "crf": str(crf),
            "x264-params": f"keyint={k}:min-keyint={k}:scenecut=0",
        }
        self._ctx, self._pts, self._av = ctx, 0, av

    def encode(self, rgb: np.ndarray) -> list[Packet]:
        """Encode one ``(H, W, 3) uint8`` RGB frame of the encoder's size (or larger by one)."""
        img = np.ascontiguousarray(rgb[: self.height, : self.width])
        if img.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"frame of shape {rgb.shape} does not match the video size "
                f"{self.width}x{self.height}"
            )
        frame = self._av.VideoFrame.from_ndarray(img, format="rgb24")
        frame.pts = self._pts
        self._pts += 1
        return [Packet(bytes(p), bool(p.is_keyframe)) for p in self._ctx.encode(frame)]

    def close(self) -> list[Packet]:
        """Flush the encoder (zerolatency leaves nothing buffered, normally)."""
        try:
            return [Packet(bytes(p), bool(p.is_keyframe)) for p in self._ctx.encode(None)]
        except self._av.error.EOFError:
            return []
