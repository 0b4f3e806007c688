"""Input checks shared by the trackers."""

from __future__ import annotations

import numpy as np

from app.interfaces.camera import Frame


def check_rgb(frame: Frame) -> np.ndarray:
    """The frame's image, after checking it is ``(H, W, 3) uint8``.

    Raises:
        TypeError: ``frame`` is not a :class:`Frame`.
        ValueError: the image has another shape or dtype.
    """
    if not isinstance(frame, Frame):
        raise TypeError(f"expected an app.interfaces.camera.Frame, got {type(frame).__name__}")
    image = frame.image
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        shape = getattr(image, "shape", None)
        raise ValueError(f"frame {frame.index}: image must be (H, W, 3) RGB, got shape {shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"frame {frame.index}: image must be uint8, got {image.dtype}")
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise ValueError(f"frame {frame.index}: image too small, {image.shape[1]}x{image.shape[0]}")
    return image


def check_points(points: np.ndarray, num_points: int) -> np.ndarray:
    """``points`` as a float ``(num_points, 2)`` copy; NaN rows mean "unknown".

    Raises:
        ValueError: wrong shape, or a row with one NaN and one number, or an infinity.
    """
    arr = np.array(points, dtype=float, copy=True)
    if arr.shape != (num_points, 2):
        raise ValueError(f"points must have shape ({num_points}, 2) px, got {arr.shape}")
    nan = np.isnan(arr)
    if np.any(nan[:, 0] != nan[:, 1]):
        raise ValueError("a point must have both coordinates or neither (NaN, NaN)")
    if np.any(np.isinf(arr)):
        raise ValueError("points must be finite px (or NaN for unknown)")
    return arr
