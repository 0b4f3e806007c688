"""RosImageCamera on raw and JPEG topics, over ROS 1 and rosbridge, fed by ImagePublisher."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.backend.crtk.image_codec import decode_raw, encode_jpeg
from app.backend.crtk.ros_camera import RosImageCamera, RosImageCameraConfig
from app.backend.crtk.simulated.image_publisher import ImagePublisher, ImagePublisherConfig
from app.interfaces.camera import Camera, Frame

pytestmark = pytest.mark.ros


class Pattern:
    """A Camera of 64x48 frames whose content encodes the frame index."""

    resolution = (64, 48)

    def __init__(self, jpeg: bool = False) -> None:
        self.index, self.jpeg = 0, jpeg
        self.sent: dict[int, Frame] = {}

    def read(self) -> Frame:
        u, v = np.meshgrid(np.arange(64), np.arange(48))
        image = np.stack(
            [(u * 4) % 256, (v * 5) % 256, np.full_like(u, self.index % 256)], axis=2
        ).astype(np.uint8)
        frame = Frame(
            image, float(self.index), self.index, encode_jpeg(image) if self.jpeg else None
        )
        self.sent[self.index] = frame
        self.index += 1
        return frame

    def close(self) -> None:
        pass


@pytest.fixture
def publisher(ros_node, arm_ns):
    pubs: list[ImagePublisher] = []

    def make(jpeg: bool = False) -> tuple[ImagePublisher, Pattern]:
        source = Pattern(jpeg)
        pubs.append(
            ImagePublisher(source, ImagePublisherConfig(topic=f"/{arm_ns}/image_raw", rate_hz=50.0))
        )
        return pubs[-1], source

    yield make
    for p in pubs:
        p.close()


def test_raw_image_over_ros1_is_exact(publisher, arm_ns, wait_until) -> None:
    pub, source = publisher()
    cam = RosImageCamera(RosImageCameraConfig(topic=f"/{arm_ns}/image_raw"))
    try:
        assert isinstance(cam, Camera) and cam.resolution == (64, 48)
        frames: list[Frame] = []
        assert wait_until(
            lambda: (f := cam.read()) is not None and not frames.append(f) and len(frames) >= 2
        )
        frame = frames[-1]
        sent = next(f for f in source.sent.values() if f.image[0, 0, 2] == frame.image[0, 0, 2])
        np.testing.assert_array_equal(frame.image, sent.image)
        assert frame.jpeg is None
        assert abs(frame.stamp_s - time.time()) < 2.0  # the header stamp, on the ROS (wall) clock
        pub.close()
        time.sleep(0.1)
        cam.read()
        assert cam.read() is None  # nothing new since the last read
    finally:
        cam.close()


@pytest.mark.parametrize("transport", ["ros1", "rosbridge"])
def test_jpeg_passes_through(publisher, arm_ns, rosbridge, transport, wait_until) -> None:
    _pub, source = publisher(jpeg=True)
    cfg = RosImageCameraConfig(
        topic=f"/{arm_ns}/image_raw/compressed", transport=transport, rosbridge_url=rosbridge.url
    )
    cam = RosImageCamera(cfg)
    try:
        got: list[Frame] = []
        assert wait_until(
            lambda: (f := cam.read()) is not None and not got.append(f) and len(got) >= 3
        )
        frame = got[-1]
        assert frame.jpeg is not None and frame.jpeg[:2] == b"\xff\xd8"
        assert any(
            f.jpeg == frame.jpeg for f in source.sent.values()
        )  # byte-identical pass-through
        sent = next(f for f in source.sent.values() if f.jpeg == frame.jpeg)
        assert np.mean(np.abs(frame.image.astype(int) - sent.image.astype(int))) < 3.0
        assert frame.index > got[0].index
    finally:
        cam.close()


def test_no_image_gives_a_clear_error(ros_node, arm_ns) -> None:
    with pytest.raises(RuntimeError, match="no image on .*within 0.3 s"):
        RosImageCamera(RosImageCameraConfig(topic=f"/{arm_ns}/nothing", first_frame_timeout_s=0.3))


def test_raw_decoding_of_encodings_and_padding() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    bgr_padded = np.concatenate([rgb[:, :, ::-1].reshape(2, 9), np.zeros((2, 3), np.uint8)], axis=1)
    msg = {"height": 2, "width": 3, "step": 12, "encoding": "bgr8", "data": bgr_padded.tobytes()}
    np.testing.assert_array_equal(decode_raw(msg), rgb)
    mono = {"height": 1, "width": 2, "step": 2, "encoding": "mono8", "data": bytes([7, 9])}
    np.testing.assert_array_equal(decode_raw(mono)[0], [[7, 7, 7], [9, 9, 9]])
    with pytest.raises(ValueError, match="unsupported image encoding"):
        decode_raw({**msg, "encoding": "32FC1"})
