"""A slow machine is no fault; a lost camera is. Real-time engines (physics, rendering and
tracking in their own threads, as in the console) whose camera is slowed or lost by a
wrapper around the real source:

* reads that take longer than the tracking timeout but each bring a frame (the camera thread
  waiting for the CPU): no hold is reported, no FAULT, control goes on;
* frames whose processing is sometimes delayed (rendering and tracking starved) but whose
  camera is on time: no "later than usual" hold;
* a camera whose reads come back empty: no command goes out from the first control period
  without a new frame, then FAULT ("no camera frame");
* a camera that stops answering: FAULT once no read completed for ``camera_stall_fault_s``.

The decisions themselves (:class:`CameraWatch`) are checked step by step first.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.backend.engine.watchdogs import CameraWatch
from app.backend.session.factory import build_parts
from app.backend.session.presets import method_config


def test_camera_watch_tells_slow_from_lost_from_hung():
    w = CameraWatch(timeout_s=1.0, rate_hz=25.0, stall_s=5.0)
    assert w.max_empty == 25 and w.verdict(0.0) is None
    for k in range(10):  # one read every 1.5 s, each with a frame: slow, not lost
        w.read(True, 1.5 * k)
        assert w.verdict(1.5 * k + 1.4) is None
    for k in range(24):  # quick empty reads: missing, not yet lost
        w.read(False, 20.0 + 0.04 * k)
    assert w.verdict(21.0) is None and w.missing_s() == pytest.approx(24 / 25)
    w.read(False, 21.0)
    assert w.verdict(21.0) == "lost"
    w.read(True, 21.1)  # a frame: back
    assert w.verdict(21.1) is None and w.missing_s() == 0.0
    assert w.verdict(26.0) is None and w.verdict(26.2) == "hung"  # no read for > 5 s


class _Camera:
    """The real source, slowed or lost on demand (reads happen in the camera thread)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.read_delay_s = 0.0  # before the read: the thread waits for the CPU
        self.every_nth_processing_s = (0, 0.0)  # (n, s): after every n-th read, processing
        self.lost = False
        self.hang = threading.Event()
        self.reads = 0

    def sample(self):
        while self.hang.is_set():  # never answers until released
            time.sleep(0.05)
        if self.read_delay_s:
            time.sleep(self.read_delay_s)
        self.reads += 1
        s = self.inner.sample()
        if self.lost:
            return None
        n, extra = self.every_nth_processing_s
        if n and self.reads % n == 0:
            time.sleep(extra)  # the frame was taken on time; tracking it took long
        return s

    def close(self) -> None:
        self.hang.clear()
        self.inner.close()


@pytest.fixture
def realtime():
    made = []

    def make(**engine_cfg):
        parts, factory = build_parts(
            "sim", "endowrist5", "free", 0, render=True, realtime=True, control_hz=15.0
        )
        camera = _Camera(parts.source)
        parts.source = camera
        cfg = method_config("paper", "endowrist5", len(parts.arm.joint_names), period_s=1 / 15)
        engine = SessionEngine(
            parts, cfg, EngineConfig(method="paper", **engine_cfg), factory=factory
        )
        records = []
        engine.add_sink(type("Keep", (), {"write": lambda self, r: records.append(r)})())
        made.append(engine)
        engine.start_loop()
        assert engine.submit_wait(c.Enable(home=True, source="t"), 60).ok
        u, v = parts.world.sample_target(np.random.default_rng(5))
        assert engine.submit_wait(c.SetTarget(u=float(u), v=float(v), source="t"), 30).ok
        assert engine.submit_wait(c.Start(source="t"), 30).ok
        return engine, camera, records

    yield make
    for e in made:
        e.close()


def _wait(pred, timeout_s: float = 120.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def _watchdog_events(records) -> list[str]:
    return [
        e.message
        for r in records
        for e in r.events
        if e.kind in ("tracking", "fault") or e.level == "error"
    ]


def test_reads_slower_than_the_timeout_that_bring_frames_are_no_fault(realtime):
    engine, camera, records = realtime(camera_stall_fault_s=60.0)
    camera.read_delay_s = 1.5  # longer than the 1 s tracking timeout, every read
    start = len(records)
    assert _wait(lambda: camera.reads >= 6 and len(records) > start + 30)
    assert engine.state in (EngineState.RUNNING, EngineState.CONVERGED), engine.fault_reason
    late = records[start:]
    assert not _watchdog_events(late), _watchdog_events(late)
    assert any(np.any(r.dtheta != 0) for r in late)  # control went on, on each new frame


def test_late_processing_of_on_time_frames_is_no_latency_hold(realtime):
    engine, camera, records = realtime()
    camera.every_nth_processing_s = (5, 0.3)  # a 300 ms stall after every 5th frame
    start = len(records)
    assert _wait(lambda: camera.reads >= 60)
    assert engine.state in (EngineState.RUNNING, EngineState.CONVERGED), engine.fault_reason
    late = [m for m in _watchdog_events(records[start:]) if "later than usual" in m]
    assert not late, late


def test_a_lost_camera_holds_from_the_first_period_then_faults(realtime):
    engine, camera, records = realtime()
    assert _wait(lambda: any(np.any(r.dtheta != 0) for r in records))  # moving
    camera.lost = True
    assert _wait(lambda: engine.state is EngineState.FAULT)
    assert "no camera frame" in engine.fault_reason, engine.fault_reason
    # no command without a new frame, from the first period of the loss on
    missing = [r for r in records if r.controller_status == "no_frame"]
    assert missing and all(not np.any(r.dtheta) for r in missing)
    assert all(not np.any(r.dtheta) for r in records if r.state is EngineState.FAULT)


def test_a_camera_that_stops_answering_faults_after_the_stall_limit(realtime):
    engine, camera, records = realtime(camera_stall_fault_s=2.0)
    assert _wait(lambda: len(records) > 10)
    camera.hang.set()
    assert _wait(lambda: engine.state is EngineState.FAULT)
    assert "has not answered" in engine.fault_reason, engine.fault_reason
    camera.hang.clear()


def test_a_frame_used_after_newer_reads_keeps_its_age_at_acquisition():
    """The control thread, starved, may use a frame after the camera loop has read newer
    ones: its age is still the one taken when it was read, not the time it waited for us."""
    parts, factory = build_parts(
        "sim", "endowrist5", "free", 0, render=False, realtime=True, control_hz=15.0
    )
    cfg = method_config("paper", "endowrist5", len(parts.arm.joint_names), period_s=1 / 15)
    engine = SessionEngine(parts, cfg, EngineConfig(method="paper"), factory=factory)
    try:
        first = engine._read_source()
        newer = [engine._read_source() for _ in range(3)]
        assert first is not None and all(s is not None for s in newer)
        acquired = engine.frame_age(first, first.stamp_s)
        much_later = first.stamp_s + 5.0  # the arm's clock when the control thread got to it
        assert engine.frame_age(first, much_later) == acquired
        assert acquired < 1.0
    finally:
        engine.close()
