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


def _holders_and_goals(recs) -> list[tuple[str | None, str]]:
    """(holder at that moment, goal source) for every goal event of ``recs``, in order."""
    holder, out = None, []
    for ev in (e for r in recs for e in r.events):
        if ev.kind == "control" and "released" not in ev.message and "did not" not in ev.message:
            holder = ev.data["source"]
        elif ev.kind == "goal":
            out.append((holder, ev.data["source"]))
    return out


def test_two_operators_racing_for_control_never_both_command(make):
    """Two threads submit at the same time every round (their order within a round is up to
    the scheduler); the test's thread applies each round with one step. Take-overs are
    scheduled by round, so both operators hold control for some rounds whatever the order."""
    engine = make("endowrist5", "free", seed=5)
    start(engine)
    names, rounds = ("gui:a", "gui:b"), 30
    takeover = {0: "gui:a", 5: "gui:b", 10: "gui:a", 15: "gui:b", 20: "gui:a", 25: "gui:b"}
    results: dict[str, list] = {n: [] for n in names}
    submitted, errors = threading.Barrier(3, timeout=30), []

    def operator(name: str, u: float) -> None:
        try:
            for i in range(rounds):
                futs = []
                if takeover.get(i) == name:  # an impatient operator takes control over
                    futs.append(engine.submit(c.AcquireControl(force=True, source=name)))
                futs.append(engine.submit(c.SetTarget(u=u, v=100.0 + i, source=name)))
                submitted.wait()  # both submitted: the test's thread steps once
                results[name].append((i, futs[-1].result(timeout=30)))
                for f in futs[:-1]:
                    assert f.result(timeout=30).ok
        except BaseException as exc:  # noqa: BLE001 - reported by the test's thread
            errors.append(exc)
            submitted.abort()

    assert engine.submit_wait(c.ReleaseControl(source=SRC)).ok
    run(engine, 1)  # the set-up's events (its own goal) are not part of the race
    threads = [
        threading.Thread(target=operator, args=a) for a in zip(names, (60.0, 200.0), strict=True)
    ]
    for t in threads:
        t.start()
    recs = []
    for _ in range(rounds):
        try:
            submitted.wait()
        except threading.BrokenBarrierError:
            break
        recs.append(engine.step())
    for t in threads:
        t.join(timeout=60)
    assert not errors, errors
    assert engine.arbiter.holder == "gui:b"  # the last take-over
    # never both: every goal applied came from whoever held control at that moment
    pairs = _holders_and_goals(recs)
    assert len(pairs) >= rounds - 6 and all(h == src for h, src in pairs), pairs
    for name in names:
        refused = [res for _, res in results[name] if not res.ok]
        assert all(r.code == "denied" and "control is held by" in r.message for r in refused)
        # a round after its own take-over (not the take-over round itself) always lands
        held = [i for i, res in results[name] if res.ok]
        assert any(i - 1 in takeover and takeover[i - 1] == name for i in held), (name, held)
    assert engine.goal.gamma_d[0] in (60.0, 200.0)  # one operator's target, never a mix
    res = engine.submit_wait(c.SetTarget(u=150.0, v=150.0, source="gui:a"))
    assert not res.ok and res.code == "denied"
    assert engine.submit_wait(c.EStop(source="gui:a")).ok  # but anyone may stop the robot


def test_a_command_queued_before_a_takeover_is_refused_when_it_applies(make):
    """The holder's command passes the check at submit, a take-over is queued before it:
    applied after the take-over, it must be refused (else both operators command)."""
    engine = make("endowrist5", "free", seed=5)
    start(engine)
    assert engine.submit_wait(c.AcquireControl(force=True, source="gui:a")).ok
    take = engine.submit(c.AcquireControl(force=True, source="gui:b"))
    late = engine.submit(c.SetTarget(u=60.0, v=100.0, source="gui:a"))  # gui:a still holds
    goal = engine.goal
    engine.step()
    assert take.result(timeout=5).ok and engine.arbiter.holder == "gui:b"
    res = late.result(timeout=5)
    assert not res.ok and res.code == "denied" and "control is held by gui:b" in res.message
    assert engine.goal == goal
