"""The camera protocol and its frame.

Images are ``(H, W, 3) uint8`` RGB; pixel ``(u, v)`` has its origin at the top-left corner of
the image, ``u`` to the right, ``v`` down, and pixel ``i`` covers ``[i, i + 1)``.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np


@dataclasses.dataclass(frozen=True)
class Frame:
    """One camera image."""

    image: np.ndarray
    """``(H, W, 3) uint8`` RGB."""
    stamp_s: float
    """Capture time on the source's clock (sim time, header stamp or capture time), s."""
    index: int
    """Frame counter of the source, starting at 0."""
    jpeg: bytes | None = None
    """The frame as JPEG when the source already delivered it compressed (pass-through)."""


@runtime_checkable
class Camera(Protocol):
    """A source of frames."""

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` in px."""
        ...

    def read(self) -> Frame | None:
        """The newest frame, or None when no new frame is available (dropped or not yet)."""
        ...

    def close(self) -> None:
        """Release the device; idempotent."""
        ...
