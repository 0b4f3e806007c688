"""A camera that plays given frames: arrays, encoded images (JPEG/PNG bytes) or :class:`Frame`\\ s.

For offline tests and recorded sessions. Each item becomes a :class:`~app.interfaces.camera.Frame`:

* an ``(H, W, 3) uint8`` RGB array;
* ``bytes``: an encoded image, decoded with ``cv2.imdecode``; JPEG bytes are also passed
  through as ``Frame.jpeg`` (no re-encoding for the recorder or the GUI);
* a :class:`Frame`, used as it is (its stamp, unless ``stamps`` are given).

Stamps come from ``stamps``, else from :class:`Frame` items, else ``index / fps``.
``realtime=False`` returns the next item on every ``read()``; ``realtime=True`` returns the
newest item whose stamp has passed since the first ``read()`` (older ones are skipped, as a
live camera would drop them). An item that cannot be decoded is skipped with an error
event; nothing raises after construction.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterable, Iterator, Sequence

import cv2
import numpy as np

from app.backend.cameras.events import CameraError, CameraEvent, EventLog
from app.interfaces.camera import Frame

Item = np.ndarray | bytes | Frame
"""What :class:`ReplayCamera` plays."""

_JPEG_MAGIC = b"\xff\xd8\xff"


def decode_item(item: Item, index: int) -> tuple[np.ndarray, bytes | None]:
    """``(RGB image, JPEG bytes or None)`` of one item; raises :class:`CameraError` if invalid."""
    if isinstance(item, Frame):
        return decode_item(item.image, index)[0], item.jpeg
    if isinstance(item, bytes | bytearray | memoryview):
        data = bytes(item)
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CameraError(f"replay item {index}: {len(data)} bytes are not a decodable image")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), data if data[:3] == _JPEG_MAGIC else None
    if isinstance(item, np.ndarray):
        if item.ndim != 3 or item.shape[2] != 3 or item.dtype != np.uint8:
            raise CameraError(
                f"replay item {index}: expected an (H, W, 3) uint8 RGB array, "
                f"got shape {item.shape} dtype {item.dtype}"
            )
        return item, None
    raise CameraError(f"replay item {index}: unsupported type {type(item).__name__}")


class ReplayCamera:
    """Plays a sequence of images; implements :class:`app.interfaces.camera.Camera`.

    Args:
        items: The frames, in order (a sequence, or any iterable: read lazily).
        fps: Frame rate for items without stamps, frames/s.
        stamps: One stamp per item, s (overrides :class:`Frame` stamps).
        realtime: Pace by the stamps (newest wins) instead of one item per ``read()``.
        loop: Start again after the last item (stamps keep increasing).

    Raises:
        CameraError: no items, or the first item is not an image.
        ValueError: ``fps`` not positive.
    """

    def __init__(
        self,
        items: Iterable[Item],
        *,
        fps: float = 30.0,
        stamps: Sequence[float] | None = None,
        realtime: bool = False,
        loop: bool = False,
    ) -> None:
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.fps, self.realtime, self.loop = float(fps), realtime, loop
        self._stamps = None if stamps is None else [float(s) for s in stamps]
        self._items: Sequence[Item] | None = items if isinstance(items, Sequence) else None
        self._iter: Iterator[Item] = iter(items)
        if loop and self._items is None:
            self._items = list(self._iter)  # looping needs the items again
        if self._items is not None:
            self._iter = iter(self._items)
        first = next(self._iter, None)
        if first is None:
            raise CameraError("replay camera: no frames to play")
        image, _ = decode_item(first, 0)
        self._resolution = (image.shape[1], image.shape[0])
        self._iter = itertools.chain([first], self._iter)
        self._events = EventLog()
        self._next = 0  # index of the next item, counting loops
        self._pass = 0  # completed passes through the items
        self._period_s = 0.0  # length of one pass, s (for looped stamps)
        self._last_stamp = 0.0  # stamp of the last frame within its pass, s
        self._pending: Frame | None = None
        self._wall0: float | None = None
        self._ended = False
        self._closed = False

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` px of the first item."""
        return self._resolution

    @property
    def eof(self) -> bool:
        """Every item has been played (never with ``loop``)."""
        return self._ended and self._pending is None

    def drain_events(self) -> list[CameraEvent]:
        """Return and clear the events (skipped items, end) since the last call."""
        return self._events.drain()

    def read(self) -> Frame | None:
        """The next frame (or, in real time, the newest one due); None when none is."""
        if self._closed:
            return None
        if not self.realtime:
            frame, self._pending = self._pending or self._advance(), None
            return frame
        now = time.monotonic()
        if self._wall0 is None:
            self._pending = self._advance()
            if self._pending is None:
                return None
            self._wall0 = now - self._pending.stamp_s
        newest = None
        while self._pending is not None and self._pending.stamp_s <= now - self._wall0:
            newest, self._pending = self._pending, self._advance()
        return newest

    def close(self) -> None:
        """Stop playing; idempotent."""
        self._closed = True
        self._pending = None

    def _advance(self) -> Frame | None:
        """Decode the next playable item into a frame; None at the end."""
        while not self._ended:
            item = next(self._iter, None)
            if item is None:
                if not self.loop or self._items is None or self._next == 0:
                    self._ended = True
                    self._events.add("info", f"replay: end after {self._next} frames")
                    return None
                self._pass += 1
                self._period_s = self._last_stamp + 1.0 / self.fps
                self._iter = iter(self._items)
                continue
            k = self._next
            position = k - self._pass * len(self._items) if self._items is not None else k
            self._next += 1
            try:
                image, jpeg = decode_item(item, position)
            except CameraError as exc:
                self._events.add("error", f"{exc}; skipped")
                continue
            stamp = self._stamp(item, position) + self._pass * self._period_s
            self._last_stamp = stamp - self._pass * self._period_s
            return Frame(image=image, stamp_s=stamp, index=k, jpeg=jpeg)
        return None

    def _stamp(self, item: Item, position: int) -> float:
        if self._stamps is not None and position < len(self._stamps):
            return self._stamps[position]
        if isinstance(item, Frame) and self._stamps is None:
            return float(item.stamp_s)
        return position / self.fps
