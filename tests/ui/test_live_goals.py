"""The live image on real sessions: shape fits and paths drawn, each camera frame pushed once.

Real MuJoCo sessions (cm3 and an EM-tracker EndoWrist in lockstep, a real-time EndoWrist
with its camera loop) and a real viser server; no browser.
"""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.session.factory import build_parts
from app.backend.session.presets import method_config
from app.ui import overlay as ov
from app.ui.browser_driver import wait_for
from app.ui.console import Console
from app.ui.live_image import LiveImage
from app.ui.status_view import read_status


def _engine(robot: str, **kw) -> SessionEngine:
    parts, factory = build_parts("sim", robot, "free", 0, **kw)
    n = len(parts.arm.joint_names)
    return SessionEngine(parts, method_config("paper", robot, n), EngineConfig(), factory=factory)


@pytest.fixture(scope="module")
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def _share(img: np.ndarray, pts, colour, scale: int = 2, r: int = 2) -> float:
    hits = 0
    for u, v in np.asarray(pts, dtype=float):
        x, y = round(u * scale), round(v * scale)
        patch = img[max(0, y - r) : y + r + 1, max(0, x - r) : x + r + 1].reshape(-1, 3).astype(int)
        hits += bool(np.any(np.all(np.abs(patch - colour) < 40, axis=1)))
    return hits / len(pts)


def test_s_shape_arcs_path_and_redraws_on_a_still_cm3(server):
    engine = _engine("cm3")
    try:
        live = LiveImage(server, engine.parts.resolution, scale=2, jpeg_quality=80, trace_points=50)
        engine.step()  # lockstep: one camera sample
        assert engine.submit_wait(c.SetShape(radii=(300.0, -300.0), source="t")).ok
        assert live.refresh(engine.snapshot(), now=0.0)
        data, img = live.last_drawn
        assert len(data.arcs) == 2 and data.circle is None and len(data.circle_points) == 5
        for arc, colour in zip(data.arcs, ov.ARCS, strict=True):  # one colour per segment
            assert _share(img, arc[2:-2], colour) > 0.8
        assert read_status(engine.snapshot()).shape.count("R ") == 2
        # The same frame is not encoded again; an overlay change redraws it only when stale.
        assert not live.refresh(engine.snapshot(), now=0.1) and live.frames_encoded == 1
        assert engine.submit_wait(c.SetMixed(u=150.0, v=100.0, radius_px=250.0, source="t")).ok
        assert not live.refresh(engine.snapshot(), now=0.1) and live.frames_encoded == 1
        live.refresh(engine.snapshot(), now=0.1 + live.stale_s)
        assert live.frames_encoded == 2 and live.redraws == 1
        data, img = live.last_drawn
        assert data.target == (150.0, 100.0) and len(data.arcs) == 1
        engine.step()  # a new frame: drawn once, not counted as a redraw
        live.refresh(engine.snapshot(), now=0.2 + live.stale_s)
        assert live.frames_encoded == 3 and live.redraws == 1
        rows = ((0.0, 150.0, 100.0), (2.0, 170.0, 100.0), (4.0, 170.0, 120.0))
        assert engine.submit_wait(c.SetPath(points=rows, source="t")).ok
        live.refresh(engine.snapshot(), now=10.0)
        data, img = live.last_drawn
        assert data.path is not None and _share(img, [(160.0, 100.0), (170.0, 110.0)], ov.PATH) == 1
        assert read_status(engine.snapshot()).path.startswith("approach 0.0/4.0 s")
    finally:
        engine.close()


def test_a_sensor_session_draws_no_points_and_reports_mm(server):
    engine = _engine("endowrist5", feedback="em")
    try:
        live = LiveImage(server, engine.parts.resolution, scale=2, jpeg_quality=80, trace_points=50)
        engine.step()
        assert np.shape(engine.latest_sample().points)[-1] == 3
        live.refresh(engine.snapshot(), now=0.0)
        data, _ = live.last_drawn
        assert data.points is None and data.trace is None  # mm are not pixels
        view = read_status(engine.snapshot())
        assert view.unit == "mm" and view.feedback == "em"
        assert not engine.submit_wait(c.SetTarget(u=100.0, v=100.0, source="t")).ok
    finally:
        engine.close()


def test_every_camera_frame_is_pushed_once_as_it_arrives():
    engine = _engine("endowrist5", realtime=True, control_hz=15.0)
    console = None
    try:
        engine.start_loop()
        first = wait_for(engine.latest_sample, 20, "the first camera sample")
        again = engine.wait_sample(first.index, 5.0)
        assert again is not None and again.index != first.index
        console = Console(engine, port=0)
        live = console.live
        wait_for(lambda: live.frames_encoded, 10, "the first push")
        enc0, start = live.frames_encoded, engine.latest_sample().index
        wait_for(lambda: engine.latest_sample().index >= start + 30, 20, "30 more camera frames")
        console.stop()
        produced = engine.latest_sample().index - start
        assert live.redraws == 0  # no frame was encoded twice
        assert 1 <= live.frames_encoded - enc0 <= produced + 1
        engine.stop_loop()
        last = engine.latest_sample().index
        assert engine.wait_sample(last, 0.1) is None  # no camera loop: nothing new
    finally:
        if console is not None:
            console.stop()
        engine.close()
