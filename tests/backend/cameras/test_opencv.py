"""OpenCVCamera on a real MP4 file and a real MJPEG-over-HTTP stream that vanishes and returns."""

from __future__ import annotations

import time

import pytest

from app.backend.cameras import CameraError, OpenCVCamera, OpenCVCameraConfig
from app.interfaces.camera import Camera


def wait_for(predicate, timeout_s: float = 10.0, poll_s: float = 0.01):
    """Poll until ``predicate()`` is truthy (a generous deadline, not a speed assertion)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"condition not met within {timeout_s} s")


def test_file_fast_playback_gives_every_frame_in_order_then_eof(clip):
    with OpenCVCamera(OpenCVCameraConfig(source=str(clip.path), playback="fast")) as cam:
        assert isinstance(cam, Camera) and not cam.is_live
        assert cam.resolution == (clip.width, clip.height) and cam.nominal_fps == clip.fps
        frames = []
        while (frame := cam.read()) is not None:
            frames.append(frame)
        assert [f.index for f in frames] == list(range(clip.count))
        assert [clip.number(f.image) for f in frames] == list(range(clip.count))
        assert [f.stamp_s for f in frames] == pytest.approx(
            [k / clip.fps for k in range(clip.count)]
        )
        red = frames[0].image[:, :40].reshape(-1, 3).mean(axis=0)  # written as BGR (0, 0, 255)
        assert red[0] > 200 and red[1] < 40 and red[2] < 40  # read back as RGB
        assert frames[0].image.flags.c_contiguous
        assert cam.read() is None and cam.eof
        assert any("end of file after 12 frames" in e.message for e in cam.drain_events())


def test_file_realtime_playback_keeps_only_the_newest_frame(clip):
    with OpenCVCamera(str(clip.path)) as cam:
        # Read nothing until the reader has played the whole clip at its own rate ...
        wait_for(lambda: any("end of file" in e.message for e in cam.drain_events()))
        # ... then only the newest frame is there: nothing was queued.
        last = cam.read()
        assert last.index == clip.count - 1 and clip.number(last.image) == clip.count - 1
        assert last.stamp_s == pytest.approx((clip.count - 1) / clip.fps)
        assert cam.read() is None and cam.eof


def test_file_realtime_reads_never_repeat_a_frame(clip):
    with OpenCVCamera(str(clip.path)) as cam:
        seen, deadline = [], time.monotonic() + 10.0
        while not cam.eof:
            assert time.monotonic() < deadline, "the clip never ended"
            frame = cam.read()
            if frame is not None:
                seen.append(frame)
            time.sleep(0.005)
        indices = [f.index for f in seen]
        assert indices == sorted(set(indices)) and indices[-1] == clip.count - 1
        assert all(clip.number(f.image) == f.index for f in seen)


def test_file_loop_restarts_with_increasing_stamps(clip):
    cfg = OpenCVCameraConfig(source=str(clip.path), playback="fast", loop=True)
    with OpenCVCamera(cfg) as cam:
        frames = [cam.read() for _ in range(2 * clip.count + 3)]
    assert all(f is not None for f in frames)
    stamps = [f.stamp_s for f in frames]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert stamps[clip.count] == pytest.approx(clip.count / clip.fps)
    assert [clip.number(f.image) for f in frames[clip.count : clip.count + 3]] == [0, 1, 2]


def test_open_errors_are_clear(tmp_path):
    with pytest.raises(CameraError, match="does not exist"):
        OpenCVCamera(str(tmp_path / "missing.mp4"))
    with pytest.raises(CameraError, match="is a directory"):
        OpenCVCamera(str(tmp_path))
    text = tmp_path / "notes.mp4"
    text.write_text("not a video\n" * 100)
    with pytest.raises(CameraError, match="cannot decode video notes.mp4"):
        OpenCVCamera(str(text))
    with pytest.raises(CameraError, match="cannot open camera 9: no such device"):
        OpenCVCamera(9)
    with pytest.raises(CameraError, match="cannot open stream"):
        OpenCVCamera(OpenCVCameraConfig(source="http://127.0.0.1:9/none.mjpg", open_timeout_s=1))
    with pytest.raises(ValueError, match="playback"):
        OpenCVCameraConfig(playback="slow")


def test_close_is_idempotent_and_read_after_close_is_none(clip):
    cam = OpenCVCamera(str(clip.path))
    cam.close()
    cam.close()
    assert cam.read() is None


def test_stream_that_vanishes_is_reported_then_reconnected(mjpeg_server):
    cfg = OpenCVCameraConfig(
        source=mjpeg_server.url, read_timeout_s=1.0, reconnect_interval_s=0.2, open_timeout_s=2.0
    )
    with OpenCVCamera(cfg) as cam:
        assert cam.is_live and cam.resolution == (160, 120)
        frame = wait_for(cam.read)
        assert frame.image.shape == (120, 160, 3) and frame.stamp_s <= time.monotonic()

        mjpeg_server.stop()  # the camera disappears
        wait_for(lambda: not cam.connected)
        cam.read()  # at most one frame captured before the loss
        time.sleep(0.5)  # reopening fails meanwhile (every 0.2 s): still no frame, same reason
        assert cam.read() is None and cam.read() is None and not cam.connected
        assert "no frame" in cam.error and "reconnecting failed: cannot open stream" in cam.error
        events = cam.drain_events()
        assert any(e.level == "error" and "reconnecting every 0.2 s" in e.message for e in events)

        mjpeg_server.start()  # same port: the camera is back
        after = wait_for(cam.read)
        assert cam.connected and cam.error is None and after.index > frame.index
        assert any("reconnected" in e.message for e in cam.drain_events())
