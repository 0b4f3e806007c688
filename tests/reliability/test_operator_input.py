"""Operator input at the engine through the GUI's public pieces (:mod:`app.ui.pixel` click
rays, :class:`app.ui.clicks.ClickTool`) and the API: clicks outside the image, rapid clicks,
non-numeric input, and two operators racing for control. Nothing bad is sent, nothing is
lost, and only the operator holding control moves the robot.

(The browser end to end, with Debian's Chromium: tests/ui/test_browser.py.)
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.backend.api.server import create_app
from app.backend.engine import commands as c
from app.ui.clicks import ClickTool
from app.ui.pixel import ImagePlane, PixelHit, ray_to_pixel

from .conftest import SRC, moving, run, start


def _ray_at(plane: ImagePlane, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """A click ray from a viewer 0.5 m in front of the plane through pixel (u, v)."""
    point = plane.pixel_to_world(u, v)
    normal = plane.rotation()[:, 2]
    origin = point - 0.5 * normal
    return origin, point - origin


@pytest.mark.parametrize("uv", [(-5.0, 100.0), (400.0, 10.0), (10.0, 240.0), (320.0, 0.0)])
def test_a_click_outside_the_image_sends_nothing_and_says_so(make, uv):
    engine = make("endowrist5", "free")
    plane = ImagePlane(resolution=engine.parts.resolution)
    hit = ray_to_pixel(*_ray_at(plane, *uv), plane)
    assert hit is not None and not hit.inside
    out = ClickTool(source="gui:a").click(hit, ())
    assert out.command is None and "inside the camera image" in out.notice
    missed = ClickTool(source="gui:a").click(ray_to_pixel((0, 0, 0), (math.nan, 0, 1), plane), ())
    assert missed.command is None and missed.notice
    # a forged in-image flag with an outside pixel is still refused by the engine
    forged = ClickTool(source="gui:a").click(PixelHit(uv[0], uv[1], True), ())
    res = engine.submit_wait(forged.command)
    assert not res.ok and res.code == "invalid" and engine.goal is None


def test_rapid_clicks_each_land_in_order_and_the_last_one_wins(make):
    engine = make("endowrist5", "free", seed=4)
    start(engine)
    tool = ClickTool(source=SRC)
    plane = ImagePlane(resolution=engine.parts.resolution)
    rng = np.random.default_rng(0)
    clicks = [(float(rng.uniform(40, 280)), float(rng.uniform(40, 200))) for _ in range(60)]
    futures = []
    for u, v in clicks:  # 60 clicks between two control steps
        hit = ray_to_pixel(*_ray_at(plane, u, v), plane)
        futures.append(engine.submit(tool.click(hit, ()).command))
    rec = engine.step()
    assert all(f.result(timeout=1).ok for f in futures)
    goals = [tuple(e.data["gamma_d"]) for e in rec.events if e.kind == "goal"]
    assert len(goals) == 61  # the start target and every click: none lost
    np.testing.assert_allclose(goals[1:], clicks, atol=1e-6)  # in order
    np.testing.assert_allclose(engine.goal.gamma_d, clicks[-1], atol=1e-6)
    assert moving(run(engine, 20))


@pytest.mark.parametrize(
    ("path", "body"),
    [
        ("/api/target", {"u": "left", "v": 10}),
        ("/api/target", {"u": [1, 2], "v": 10}),
        ("/api/target", {"u": None, "v": None}),
        ("/api/jog", {"joint": 0, "delta": "a lot"}),
        ("/api/jog", {"joint": {"x": 1}, "delta": 0.1}),
        ("/api/curvature", {"radius_px": "300px"}),
        ("/api/params", {"beta": "0.5;DROP"}),
        ("/api/nogo", {"rects": [["a", "b", "c", "d"]]}),
    ],
)
def test_non_numeric_input_is_refused_and_changes_nothing(make, path, body):
    engine = make("endowrist5", "free")
    start(engine, target=(100.0, 100.0))
    before = (engine.goal, engine.state, engine.controller_config, engine.nogo)
    with TestClient(create_app(engine)) as client:
        method = client.put if path == "/api/params" else client.post
        r = method(path, json=body, headers={"X-DDPMI-Client": "t"})
    assert r.status_code == 422 and r.json()["detail"]
    assert (engine.goal, engine.state, engine.controller_config, engine.nogo) == before


def test_two_operators_racing_for_control_never_both_command(make):
    engine = make("endowrist5", "free", seed=5)
    start(engine)
    accepted: dict[str, list] = {"gui:a": [], "gui:b": []}
    barrier = threading.Barrier(2)

    def operator(name: str, u: float) -> None:
        barrier.wait()
        for i in range(30):
            if i % 10 == 0:  # take control over, as an impatient second operator would
                engine.submit(c.AcquireControl(force=True, source=name)).result(timeout=10)
            fut = engine.submit(c.SetTarget(u=u, v=100.0 + i, source=name))
            accepted[name].append((fut, fut.result(timeout=10)))

    assert engine.submit_wait(c.ReleaseControl(source=SRC)).ok

    threads = [threading.Thread(target=operator, args=(n, u)) for n, u in (("gui:a", 60.0),
                                                                         ("gui:b", 200.0))]  # fmt: skip
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        engine.step()
    recs = run(engine, 3)
    holder = engine.arbiter.holder
    assert holder in ("gui:a", "gui:b")
    for ev in [e for r in recs for e in r.events if e.kind == "goal"]:
        assert ev.data["source"] == holder
    # every refusal names the holder and says how to take over; nothing is half-applied
    for results in accepted.values():
        for _, res in results:
            if not res.ok:
                assert res.code == "denied" and "control is held by" in res.message
    assert all(any(res.ok for _, res in r) for r in accepted.values())  # both got turns
    assert engine.goal.gamma_d[0] in (60.0, 200.0)  # one operator's target, never a mix
    other = "gui:b" if holder == "gui:a" else "gui:a"
    res = engine.submit_wait(c.SetTarget(u=150.0, v=150.0, source=other))
    assert not res.ok and res.code == "denied"
    assert engine.submit_wait(c.EStop(source=other)).ok  # but anyone may stop the robot
