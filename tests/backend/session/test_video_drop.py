"""A live source that drops (an MJPEG stream served on loopback stops) is reported by name,
the arm holds, and the stream is reconnected when it comes back."""

from __future__ import annotations

import time

import numpy as np

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.presets import method_config
from app.backend.session.video import VideoOptions
from tests.backend.cameras.conftest import MjpegServer


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def camera_events(engine: SessionEngine) -> list[str]:
    return [e.message for e in engine.recent_events(200) if e.kind == "camera"]


def test_a_dropped_stream_is_reported_held_and_reconnected() -> None:
    server = MjpegServer()
    server.start()
    video = VideoOptions(camera=f"opencv:{server.url}", points="40,60;120,60")
    factory = sim_factory(SimOptions(render=True, video=video))
    parts = factory("cm3", "free", 0)
    assert not parts.lockstep  # a live camera has its own clock: the simulator runs in real time
    engine = SessionEngine(
        parts, method_config("ddpmi", "cm3", len(parts.arm.joint_names)), EngineConfig()
    )
    try:
        engine.start_loop()
        assert engine.submit_wait(c.Enable(home=True, source="test"), timeout_s=30).ok
        wait_for(lambda: engine.latest_sample() is not None, 30, "frames from the stream")
        held = np.asarray(parts.arm.setpoint_js().position, float)
        server.stop()
        wait_for(
            lambda: any("stream" in m and "reconnecting" in m for m in camera_events(engine)),
            30,
            "the lost stream reported",
        )
        assert any(server.url in m for m in camera_events(engine))  # named
        server.start()  # same port
        wait_for(
            lambda: any("reconnected" in m for m in camera_events(engine)), 30, "the reconnect"
        )
        before = engine.latest_sample().index
        wait_for(lambda: engine.latest_sample().index != before, 30, "frames again")
        # nothing moved the arm meanwhile
        assert np.allclose(np.asarray(parts.arm.setpoint_js().position, float), held)
    finally:
        engine.close()
        server.stop()
