"""Fixtures: a real MP4 file written with cv2.VideoWriter, and a real MJPEG-over-HTTP stream
(the protocol IP cameras and many capture boxes speak) served on loopback."""

from __future__ import annotations

import http.server
import socketserver
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import pytest

W, H, FPS, COUNT = 160, 120, 30.0, 12


def numbered_bgr(k: int) -> np.ndarray:
    """Frame ``k`` (BGR, as OpenCV writes): left half pure red, right half grey ``10 + 8k``."""
    image = np.zeros((H, W, 3), np.uint8)
    image[:, : W // 2] = (0, 0, 255)
    image[:, W // 2 :] = 10 + 8 * (k % 30)
    return image


def grey_level(rgb: np.ndarray) -> float:
    return float(rgb[:, W // 2 + 8 :].mean())


class Clip(NamedTuple):
    """The written clip and how to read frame numbers back from it."""

    path: Path
    width: int
    height: int
    fps: float
    count: int

    @staticmethod
    def number(rgb: np.ndarray) -> int:
        """Frame number from the grey half of a decoded RGB frame (codec error << 4 levels)."""
        return int(round((grey_level(rgb) - 10) / 8))


@pytest.fixture(scope="session")
def clip(tmp_path_factory) -> Clip:
    path = tmp_path_factory.mktemp("video") / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (W, H))
    assert writer.isOpened()
    for k in range(COUNT):
        writer.write(numbered_bgr(k))
    writer.release()
    return Clip(path, W, H, FPS, COUNT)


class _Handler(http.server.BaseHTTPRequestHandler):
    def do_GET(self) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.end_headers()
        k = 0
        try:
            while self.server.streaming.is_set():  # type: ignore[attr-defined]
                data = cv2.imencode(".jpg", numbered_bgr(k))[1].tobytes()
                head = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n\r\n"
                self.wfile.write(head.encode() + data + b"\r\n")
                k += 1
                time.sleep(1 / 30)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def log_message(self, *args) -> None:
        pass


class _Server(socketserver.ThreadingMixIn, http.server.HTTPServer):
    daemon_threads = True
    allow_reuse_address = True


class MjpegServer:
    """Start, stop (the camera vanishes) and restart on the same port."""

    def __init__(self) -> None:
        self.port = 0
        self._server: _Server | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def start(self) -> None:
        self._server = _Server(("127.0.0.1", self.port), _Handler)
        self._server.streaming = threading.Event()  # type: ignore[attr-defined]
        self._server.streaming.set()  # type: ignore[attr-defined]
        self.port = self._server.server_address[1]
        threading.Thread(target=self._server.serve_forever, daemon=True).start()

    def stop(self) -> None:
        if self._server is not None:
            self._server.streaming.clear()  # type: ignore[attr-defined]
            self._server.shutdown()
            self._server.server_close()
            self._server = None


@pytest.fixture
def mjpeg_server() -> Iterator[MjpegServer]:
    server = MjpegServer()
    server.start()
    yield server
    server.stop()
