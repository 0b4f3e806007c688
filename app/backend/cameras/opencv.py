"""``cv2.VideoCapture`` as a :class:`~app.interfaces.camera.Camera`: USB device, capture card, file, URL.

Live sources (devices, streams) and files played in ``"realtime"`` are read by a thread
that keeps only the newest frame: ``read()`` never returns a queued, stale image, and the
``index`` of successive frames shows how many were skipped. A file played ``"fast"`` is
decoded on the caller's thread, one frame per ``read()``, none skipped (offline runs).

Stamps: live frames carry ``time.monotonic()`` taken as ``grab()`` returns (the capture
time on this host); file frames carry their presentation time in the file, s (plus the
clip length per completed loop).

A live source that stops delivering (unplugged, stream down) is released, reported as an
error event, and reopened every ``reconnect_interval_s``; meanwhile ``read()`` returns
None. Nothing raises after construction. ``resolution`` is what the source declares on
opening, replaced by the real size of each frame read.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Literal

import cv2
import numpy as np

from app.backend.cameras.events import CameraError, CameraEvent, EventLog
from app.backend.cameras.source import open_capture, parse_source
from app.interfaces.camera import Frame


@dataclasses.dataclass(frozen=True)
class OpenCVCameraConfig:
    """Where frames come from and how they are paced."""

    source: int | str = 0
    """Device index (``0`` = ``/dev/video0``), device path, video file path, or stream URL."""
    playback: Literal["realtime", "fast"] = "realtime"
    """Files only: at the file's own frame rate (newest frame wins), or one frame per ``read()``."""
    loop: bool = False
    """Files only: start again at the end instead of stopping."""
    width: int | None = None
    """Devices only: requested frame width, px (the device may pick another)."""
    height: int | None = None
    """Devices only: requested frame height, px."""
    fps: float | None = None
    """Devices only: requested frame rate, frames/s."""
    fourcc: str | None = None
    """Devices only: requested pixel format, e.g. ``"MJPG"`` (USB cameras at full rate)."""
    api: Literal["any", "ffmpeg", "v4l2"] = "any"
    """OpenCV backend; ``"any"`` lets OpenCV choose for devices and uses FFmpeg for files/URLs."""
    open_timeout_s: float = 5.0
    """Longest wait to open a file or stream, s."""
    read_timeout_s: float = 2.0
    """Longest wait for one frame from a stream (and a device where supported), s."""
    reconnect_interval_s: float = 1.0
    """Pause between attempts to reopen a live source that stopped, s."""
    fallback_fps: float = 30.0
    """Frame rate assumed for a file whose header gives none, frames/s."""

    def __post_init__(self) -> None:
        if self.playback not in ("realtime", "fast"):
            raise ValueError(f"playback must be 'realtime' or 'fast', got {self.playback!r}")
        for name in ("open_timeout_s", "read_timeout_s", "reconnect_interval_s", "fallback_fps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


class OpenCVCamera:
    """A camera read through OpenCV; implements :class:`app.interfaces.camera.Camera`.

    Args:
        config: A config, or just the source (device index, path or URL).

    Raises:
        CameraError: the source cannot be opened (the message says why).
    """

    def __init__(self, config: OpenCVCameraConfig | int | str = 0) -> None:
        if not isinstance(config, OpenCVCameraConfig):
            config = OpenCVCameraConfig(source=config)
        self.config = config
        self.source = parse_source(config.source)
        self._events = EventLog()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._cap: cv2.VideoCapture | None = self._open()
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.nominal_fps: float | None = float(fps) if np.isfinite(fps) and fps > 0 else None
        """The source's own frame rate, frames/s, when it declares one."""
        self._resolution = (
            int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
        self._latest: Frame | None = None
        self._returned = -1
        self._next_index = 0
        self._pass_start = 0  # frame index at which the current pass through a file began
        self._loop_offset_s = 0.0
        self._last_pts = -np.inf
        self._ended = False
        self._connected = True
        self._error: str | None = None
        self._lost_reason = ""
        self._closed = False
        self._thread: threading.Thread | None = None
        if self.is_live or config.playback == "realtime":
            self._thread = threading.Thread(target=self._run, name=self.source.label, daemon=True)
            self._thread.start()

    @property
    def is_live(self) -> bool:
        """True for devices and streams (no end, newest frame wins)."""
        return self.source.kind != "file"

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` px of the frames (updated if a reconnected device changes it)."""
        return self._resolution

    @property
    def connected(self) -> bool:
        """False while a live source is lost and being reopened."""
        return self._connected

    @property
    def error(self) -> str | None:
        """Why the source is not delivering, or None."""
        return self._error

    @property
    def eof(self) -> bool:
        """A file (not looping) has ended and its last frame has been read."""
        with self._lock:
            unread = self._latest is not None and self._latest.index != self._returned
        return self._ended and not unread

    def drain_events(self) -> list[CameraEvent]:
        """Return and clear the events (lost, reconnected, end of file) since the last call."""
        return self._events.drain()

    def read(self) -> Frame | None:
        """The newest frame not returned before, or None (none yet, lost, ended, closed)."""
        if self._closed:
            return None
        if self._thread is None:
            return None if self._ended else self._decode_next()
        with self._lock:
            frame = self._latest
            if frame is None or frame.index == self._returned:
                return None
            self._returned = frame.index
        return frame

    def close(self) -> None:
        """Stop the reader and release the source; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(self.config.read_timeout_s + self.config.reconnect_interval_s + 1.0)
        if self._thread is None or not self._thread.is_alive():
            self._release()

    def __enter__(self) -> OpenCVCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> cv2.VideoCapture:
        cfg = self.config
        return open_capture(
            self.source,
            api=cfg.api,
            open_timeout_s=cfg.open_timeout_s,
            read_timeout_s=cfg.read_timeout_s,
            width=cfg.width,
            height=cfg.height,
            fps=cfg.fps,
            fourcc=cfg.fourcc,
        )

    def _release(self) -> None:
        cap, self._cap = self._cap, None
        if cap is not None:
            cap.release()

    def _grab(self) -> tuple[np.ndarray, float] | None:
        """One frame from the open capture as ``(RGB image, stamp_s)``, or None if none came."""
        cap = self._cap
        if cap is None or not cap.grab():
            return None
        captured = time.monotonic()
        pts = cap.get(cv2.CAP_PROP_POS_MSEC) / 1e3
        ok, bgr = cap.retrieve()
        if not ok or bgr is None or bgr.ndim != 3:
            return None
        if self.is_live:
            return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), captured
        period = 1.0 / (self.nominal_fps or self.config.fallback_fps)
        if not np.isfinite(pts) or pts <= self._last_pts - self._loop_offset_s:
            pts = self._last_pts - self._loop_offset_s + period  # missing or repeated stamp
        self._last_pts = pts + self._loop_offset_s
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), self._last_pts

    def _make_frame(self, image: np.ndarray, stamp_s: float) -> Frame:
        frame = Frame(image=image, stamp_s=stamp_s, index=self._next_index)
        self._next_index += 1
        self._resolution = (image.shape[1], image.shape[0])
        return frame

    def _decode_next(self) -> Frame | None:
        """Next file frame on the caller's thread (``playback="fast"``); handles loop and end."""
        for _ in range(2):  # at most one restart per call
            try:
                got = self._grab()
            except cv2.error as exc:
                self._events.add("error", f"{self.source.label}: decode failed: {exc}")
                got = None
            if got is not None:
                return self._make_frame(*got)
            if not self._at_end_restart():
                return None
        return None

    def _at_end_restart(self) -> bool:
        """At a file's end: reopen it when looping (True), else mark it ended (False)."""
        in_pass = self._next_index - self._pass_start
        declared = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT)) if self._cap is not None else 0
        if 0 < in_pass < declared - 1:
            self._events.add(
                "warning", f"{self.source.label}: ended after {in_pass} of {declared} frames"
            )
        self._pass_start = self._next_index
        if self.config.loop and in_pass > 0 and not self._stop.is_set():
            self._release()
            self._loop_offset_s = self._last_pts + 1.0 / (
                self.nominal_fps or self.config.fallback_fps
            )
            try:
                self._cap = self._open()
                return True
            except CameraError as exc:
                self._error = str(exc)
                self._events.add("error", str(exc))
        self._ended = True
        self._events.add(
            "info", f"{self.source.label}: end of file after {self._next_index} frames"
        )
        return False

    def _run(self) -> None:
        """Reader thread: keep the newest frame; pace files; reopen lost live sources."""
        wall0: float | None = None
        stamp0 = 0.0
        while not self._stop.is_set():
            if self._cap is None:
                if self._stop.wait(self.config.reconnect_interval_s):
                    break
                self._reconnect()
                continue
            try:
                got = self._grab()
            except cv2.error as exc:
                got = None
                self._events.add("error", f"{self.source.label}: capture failed: {exc}")
            if got is None:
                if self.is_live:
                    self._lost("no frame (device unplugged, busy or stream ended)")
                elif not self._at_end_restart():
                    break
                continue
            image, stamp = got
            if not self.is_live:  # play the file at its own rate
                if wall0 is None:
                    wall0, stamp0 = time.monotonic(), stamp
                if self._stop.wait(max(0.0, wall0 + (stamp - stamp0) - time.monotonic())):
                    break
            frame = self._make_frame(image, stamp)
            with self._lock:
                self._latest = frame
        self._release()

    def _lost(self, why: str) -> None:
        self._release()
        self._connected = False
        self._lost_reason = self._error = f"{self.source.label}: {why}"
        self._events.add(
            "error", f"{self._error}; reconnecting every {self.config.reconnect_interval_s:g} s"
        )

    def _reconnect(self) -> None:
        try:
            self._cap = self._open()
        except CameraError as exc:
            self._error = f"{self._lost_reason}; reconnecting failed: {exc}"
            return
        self._connected, self._error = True, None
        self._events.add("info", f"{self.source.label}: reconnected")
