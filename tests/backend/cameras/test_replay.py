"""ReplayCamera: arrays, JPEG/PNG bytes and Frames, stamps, loop, real-time pacing, bad items."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from app.backend.cameras import CameraError, ReplayCamera
from app.interfaces.camera import Camera, Frame


def images(n: int) -> list[np.ndarray]:
    out = []
    for k in range(n):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:, :32] = (255, 0, 0)  # RGB red on the left
        img[:, 32:] = (10 + 20 * k) % 256
        out.append(img)
    return out


def jpeg(rgb: np.ndarray) -> bytes:
    return cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()


def drain(cam: ReplayCamera) -> list[Frame]:
    frames = []
    while (frame := cam.read()) is not None:
        frames.append(frame)
    return frames


def test_arrays_play_in_order_with_fps_stamps_then_eof():
    cam = ReplayCamera(images(5), fps=10.0)
    assert isinstance(cam, Camera) and cam.resolution == (64, 48)
    frames = drain(cam)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [f.stamp_s for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert frames[3].image[0, 40, 0] == 70 and cam.eof and cam.read() is None


def test_jpeg_bytes_are_decoded_to_rgb_and_passed_through():
    data = [jpeg(img) for img in images(3)]
    frames = drain(ReplayCamera(data))
    assert [f.jpeg for f in frames] == data
    left = frames[0].image[:, :24].reshape(-1, 3).mean(axis=0)
    assert left[0] > 230 and left[1] < 25 and left[2] < 25  # red stays red (RGB order)
    assert abs(float(frames[2].image[:, 40:].mean()) - 50) < 3
    png = cv2.imencode(".png", images(1)[0])[1].tobytes()
    assert drain(ReplayCamera([png]))[0].jpeg is None


def test_frames_keep_their_stamps_unless_stamps_are_given():
    given = [Frame(img, 100.0 + k, k) for k, img in enumerate(images(3))]
    assert [f.stamp_s for f in drain(ReplayCamera(given))] == [100.0, 101.0, 102.0]
    assert [f.stamp_s for f in drain(ReplayCamera(given, stamps=[5, 6, 8]))] == [5.0, 6.0, 8.0]


def test_loop_continues_stamps_and_indices():
    cam = ReplayCamera(iter(images(3)), fps=10.0, loop=True)  # an iterator is kept for looping
    frames = [cam.read() for _ in range(7)]
    assert [f.index for f in frames] == list(range(7))
    assert [f.stamp_s for f in frames] == pytest.approx([k / 10 for k in range(7)])
    assert not cam.eof


def test_a_bad_item_is_skipped_with_an_error_event():
    items = images(3)
    cam = ReplayCamera([items[0], b"garbage", np.zeros((4, 4), np.uint8), items[2]])
    frames = drain(cam)
    assert [f.index for f in frames] == [0, 3]
    errors = [e.message for e in cam.drain_events() if e.level == "error"]
    assert len(errors) == 2 and "not a decodable image" in errors[0] and "(H, W, 3)" in errors[1]


def test_unplayable_input_is_refused_at_construction():
    with pytest.raises(CameraError, match="no frames"):
        ReplayCamera([])
    with pytest.raises(CameraError, match="not a decodable image"):
        ReplayCamera([b"\xff\xd8\xff garbage"])
    with pytest.raises(ValueError, match="fps"):
        ReplayCamera(images(1), fps=0.0)


def test_realtime_returns_the_newest_due_frame_and_never_repeats():
    cam = ReplayCamera(images(40), fps=100.0, realtime=True)
    first = cam.read()
    assert first.index == 0
    time.sleep(0.1)  # about 10 more frames are due; only the newest is returned
    newest = cam.read()
    assert newest.index >= 9
    later = [f.index for f in (cam.read() for _ in range(3)) if f is not None]
    assert all(i > newest.index for i in later)
    cam.close()
    assert cam.read() is None
