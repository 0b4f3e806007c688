"""The console server without a browser: binding, share refusal, refresh, session recording."""

from __future__ import annotations

import socket
import time

import pytest
from viser import _messages

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.recording import Recorder, RecorderConfig, load_recording
from app.backend.session.factory import build_parts
from app.backend.session.presets import method_config
from app.ui.console import Console
from app.ui.session_recording import SessionRecording


@pytest.fixture(scope="module")
def engine():
    parts, factory = build_parts("sim", "endowrist5", "free", 0)  # lockstep: we step it
    eng = SessionEngine(
        parts, method_config("paper", "endowrist5", 3), EngineConfig(), factory=factory
    )
    yield eng
    eng.close()


def _wait(pred, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_binds_loopback_moves_off_a_busy_port_and_refuses_share_links(engine):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        console = Console(engine, port=taken)
        try:
            assert console.port != taken and console.url == f"http://127.0.0.1:{console.port}"
            assert console.server.get_host() == "127.0.0.1"
            assert console.server.request_share_url() is None
            # What a browser's share button would trigger: the handler looks the method up at
            # call time, so it reaches the refusal and no tunnel is created.
            handlers = console.server._websock_server._incoming_handlers[_messages.ShareUrlRequest]
            for h in handlers:
                fut = h(0, _messages.ShareUrlRequest())
                if fut is not None:
                    fut.result(timeout=5)
            assert console.server._share_tunnel is None
        finally:
            console.stop()
    with socket.socket() as s:  # the port is free again after stop()
        s.bind(("127.0.0.1", console.port))


def test_refresh_thread_pushes_frames_and_moves_the_3d_view(engine):
    console = Console(engine, port=0)
    try:
        assert console.scene3d.size > 0 and console.scene3d._handles  # robot geoms as meshes
        engine.submit_wait(c.Enable(source="t"), 30)
        for _ in range(3):
            engine.step()
        assert _wait(lambda: console.live.frames_sent >= 1), "no frame pushed to the image node"
        time.sleep(0.3)  # the refresh thread catches up with the last sample
        sent = console.live.frames_sent
        time.sleep(0.3)
        assert console.live.frames_sent == sent  # no new sample: nothing re-sent
        engine.submit_wait(c.SetTarget(u=100.0, v=80.0, source="t"))
        assert _wait(lambda: console.live.frames_sent > sent), "a new goal must redraw the overlay"
        assert _wait(lambda: console.scene3d.updates > 2)
        assert _wait(lambda: len(console.series) >= 1)
    finally:
        console.stop()
        engine.arbiter.forget("t")


def test_each_session_gets_its_own_recording(engine, tmp_path):
    recorder = Recorder(RecorderConfig(root=tmp_path, viewer=None, rrd=False, lossless=True))
    rec = SessionRecording(engine, recorder, poll_s=0.05)
    try:
        rec.start()
        first = rec.directory
        for _ in range(5):
            engine.step()
        assert engine.submit_wait(c.ChooseSession(robot="cm3", source="t"), 30).ok
        assert _wait(lambda: rec.directory not in (None, first), 30), (
            "no recording for the new session"
        )
        second = rec.directory
        for _ in range(4):
            engine.step()
    finally:
        rec.stop()
        rec.gate.close({"status": "test"})
        recorder.shutdown()
        engine.arbiter.forget("t")
    one, two = load_recording(first), load_recording(second)
    assert one.meta.robot == "endowrist5" and two.meta.robot == "cm3"
    assert len(one.steps) >= 5 and 1 <= len(two.steps) <= 4  # no step crossed over
    assert one.manifest["outcome"]["status"] == "session changed"
