"""``--camera``, ``--tracker`` and ``--points``: parsing, defaults, clear errors, picking."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.backend.cameras.choice import CameraChoice, parse_camera
from app.backend.cameras.events import CameraError
from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.headless import RunConfig, RunError, run_session
from app.backend.session.picked_points import PointsError, parse_points, picked_roles
from app.backend.session.presets import method_config
from app.backend.session.video import VideoOptions, resolve


def test_camera_forms() -> None:
    assert parse_camera("sim") == CameraChoice("sim", "")
    assert parse_camera("ros:/ecm/left/image_raw") == CameraChoice("ros", "/ecm/left/image_raw")
    assert parse_camera("opencv:0").target == "0"
    assert parse_camera("opencv:rtsp://10.0.0.2/s").target == "rtsp://10.0.0.2/s"
    for bad in ("usb0", "opencv:", "ros:image", "sim:x"):
        with pytest.raises(CameraError, match="camera"):
            parse_camera(bad)


def test_tracker_defaults_follow_the_source() -> None:
    assert resolve(VideoOptions(), "sim").tracker == "markers"
    lk = resolve(VideoOptions(tracker="lk"), "sim")
    assert (lk.tracker, lk.appearance) == ("lk", "metal")
    assert resolve(VideoOptions(camera="opencv:0"), "sim").tracker == "lk"
    assert resolve(VideoOptions(), "crtk", "/dvrk_sim/camera/image_raw").tracker == "markers"
    assert resolve(VideoOptions(), "crtk", "/ecm/left/image_raw").tracker == "lk"
    with pytest.raises(ValueError, match="--points needs the LK tracker"):
        resolve(VideoOptions(tracker="markers", points="1,2"), "sim")
    with pytest.raises(ValueError, match="needs the simulator"):
        resolve(VideoOptions(camera="sim"), "crtk")


def test_points_option() -> None:
    assert parse_points("10,20; 30.5,40") == ((10.0, 20.0), (30.5, 40.0))
    for bad in ("10", "a,b", "", "1,2,3"):
        with pytest.raises(PointsError):
            parse_points(bad)
    assert picked_roles(1) == {"tip": (0,), "all": (0,)}
    assert picked_roles(3)["curvature"] == (0, 1, 2) and picked_roles(3)["tip"] == (2,)


def test_a_missing_video_is_named(tmp_path) -> None:
    missing = tmp_path / "endoscope.mp4"
    with pytest.raises(RunError, match="endoscope.mp4"):
        run_session(RunConfig(camera=f"opencv:{missing}", target="10,10", render=True))


@pytest.fixture
def textured_clip(tmp_path):
    """A clip of a textured plate drifting right by 1 px per frame."""
    rng = np.random.default_rng(3)
    base = cv2.GaussianBlur((rng.random((240, 400)) * 255).astype(np.uint8), (5, 5), 1.5)
    path = tmp_path / "plate.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (320, 240))
    for k in range(40):
        writer.write(cv2.cvtColor(base[:, 40 - k : 360 - k], cv2.COLOR_GRAY2BGR))
    writer.release()
    return path


def test_run_on_a_video_tracks_the_given_points(textured_clip) -> None:
    seen = []
    cfg = RunConfig(
        camera=f"opencv:{textured_clip}",
        points="100,120;160,120;220,120",
        target="150,100",
        max_steps=25,
    )
    result, _ = run_session(cfg, on_step=seen.append)
    assert result["fault"] is None and len(seen) == 25
    tracked = [r for r in seen if len(r.points_valid) == 3 and all(r.points_valid)]
    assert tracked
    # the plate moves right: so do the tracked points
    first, last = tracked[0].points, tracked[-1].points
    assert np.all(last[:, 0] > first[:, 0] + 5)


def test_pick_and_repick_on_a_session(textured_clip) -> None:
    video = VideoOptions(camera=f"opencv:{textured_clip}")
    factory = sim_factory(SimOptions(render=True, video=video))
    parts = factory("cm3", "free", 0)
    engine = SessionEngine(
        parts, method_config("ddpmi", "cm3", len(parts.arm.joint_names)), EngineConfig()
    )
    try:
        assert engine.snapshot().pickable and engine.snapshot().marker_names == ()
        assert engine.submit_wait(c.Enable(home=True, source="test")).ok
        engine.step()
        refused = engine.submit_wait(c.SetTarget(u=50, v=50, source="test"))
        assert not refused.ok and "no 'tip' points" in refused.message
        outside = engine.submit_wait(c.PickPoints(points=((500.0, 10.0),), source="test"))
        assert not outside.ok and "outside" in outside.message
        assert engine.submit_wait(c.PickPoints(points=((100.0, 100.0),), source="test")).ok
        assert engine.submit_wait(c.SetTarget(u=50, v=50, source="test")).ok
        assert engine.submit_wait(c.Start(source="test")).ok
        for _ in range(3):
            rec = engine.step()
        assert list(rec.points_valid) == [True]
        three = ((100.0, 100.0), (150.0, 100.0), (200.0, 100.0))
        res = engine.submit_wait(c.PickPoints(points=three, source="test"))
        assert res.ok and "autonomy stopped" in res.message and "goal kept" in res.message
        snap = engine.snapshot()
        assert snap.state is EngineState.HOMED and len(snap.marker_names) == 3
        assert snap.roles["curvature"] == (0, 1, 2)
        engine.step()
        assert len(engine.latest_sample().points) == 3
    finally:
        engine.close()


def test_markers_take_no_picks() -> None:
    factory = sim_factory(SimOptions(render=True))
    parts = factory("cm3", "free", 0)
    engine = SessionEngine(
        parts, method_config("ddpmi", "cm3", len(parts.arm.joint_names)), EngineConfig()
    )
    try:
        res = engine.submit_wait(c.PickPoints(points=((10.0, 10.0),), source="test"))
        assert not res.ok and "--tracker lk" in res.message
    finally:
        engine.close()


def test_choose_session_switches_the_tracker() -> None:
    factory = sim_factory(SimOptions(render=True))
    parts = factory("cm3", "free", 0)
    engine = SessionEngine(
        parts,
        method_config("ddpmi", "cm3", len(parts.arm.joint_names)),
        EngineConfig(),
        factory=factory,
    )
    try:
        assert engine.snapshot().tracker == "markers"
        res = engine.submit_wait(c.ChooseSession(tracker="lk", source="test"))
        assert res.ok, res.message
        snap = engine.snapshot()
        assert snap.tracker == "lk" and snap.pickable and snap.world.appearance == "metal"
        engine.step()
        assert len(engine.latest_sample().points) == len(snap.marker_names)
        res = engine.submit_wait(c.ChooseSession(tracker="markers", source="test"))
        assert res.ok and engine.snapshot().world.appearance == "markers"
    finally:
        engine.close()
