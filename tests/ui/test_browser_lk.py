"""Operator-picked feature points from a real browser, tracked by Lucas-Kanade.

One console (real-time MuJoCo EndoWrist rendered bare metal, ``--tracker lk``) and one
headless Chromium page: the operator picks a point on the background (LK cannot follow it:
it is marked lost and the status says so), re-picks the tip without restarting, clicks a
target and starts; the loop converges on the LK-tracked tip.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine.telemetry import EngineState
from app.ui import browser_driver as bd

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


@pytest.fixture(scope="module")
def app(start_console):
    console_app = start_console(record=False, tracker="lk")
    yield console_app
    console_app.stop()


def click_point(page, s, k: int, u: float, v: float, tries: int = 3) -> None:
    """Click pick ``k`` and wait until the draft holds it; a click that does not show up is
    clicked again, as an operator would (on a loaded machine one went missing in CI)."""
    for attempt in range(tries):
        bd.close_notifications(page)
        bd.click_pixel(page, s, u, v)
        try:
            bd.wait_for(lambda: len(s.tool.picks) > k, 20, f"picked point {k + 1}")
            return
        except TimeoutError:
            if attempt == tries - 1:
                raise


def pick(page, s, engine, points) -> None:
    page.get_by_role("button", name="points", exact=True).click()
    bd.wait_for(lambda: s.tool.mode == "points", 30, "the points click mode")
    for k, (u, v) in enumerate(points):
        click_point(page, s, k, u, v)
    if len(s.tool.picks) != len(points):  # a late click and its repeat both arrived: redo
        page.get_by_role("button", name="Clear picked points").click()
        bd.wait_for(lambda: not s.tool.picks, 30, "the draft cleared")
        for k, (u, v) in enumerate(points):
            click_point(page, s, k, u, v)
    assert len(s.tool.picks) == len(points)
    before = engine.parts.source.picks
    page.get_by_role("button", name="Track picked points").click()
    bd.wait_for(lambda: engine.parts.source.picks > before, 30, "PickPoints in the engine")
    # the GUI clears its draft in the command's on-ok callback, after the engine took it
    bd.wait_for(lambda: not s.tool.picks, 30, "the accepted draft cleared")
    assert len(engine.parts.marker_names) == len(points)


def test_picked_points_are_tracked_a_lost_one_marked_and_lk_converges(app, ui, artifacts):
    page, s = ui
    engine, live, world = app.engine, app.console.live, app.engine.parts.world
    assert engine.snapshot().tracker == "lk" and world.appearance == "metal"
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Enable + home").click()
    bd.wait_for(lambda: engine.state is EngineState.HOMED, 30, "enabled and homed")
    bd.open_tab(page, "Goal")
    tip = tuple(float(x) for x in world.true_points()[-1])  # where the operator sees the tip
    # A point on the plain background has no texture: LK loses it, the GUI marks it.
    pick(page, s, engine, [(24.0, 200.0), tip])
    bd.wait_for(
        lambda: [x.value for x in engine.latest_sample().status] == ["lost", "ok"],
        30,
        "the background point lost, the tip tracked",
    )
    lost = page.locator("[data-status='lost']").first
    bd.wait_for(lambda: "re-pick" in lost.inner_text(), 30, "the lost point in the status")
    bd.wait_for(
        lambda: (
            live.last_drawn is not None
            and len(live.last_drawn[0].points) == 2
            and not live.last_drawn[0].valid[0]
            and np.all(np.isfinite(live.last_drawn[0].points[0]))
        ),
        30,
        "a cross where the lost point was",
    )
    # Re-pick, same session: only the tip.
    pick(page, s, engine, [tip])
    assert engine.parts.marker_names == ("tip",) and engine.parts.roles["tip"] == (0,)
    bd.wait_for(
        lambda: [x.value for x in engine.latest_sample().status] == ["ok"], 30, "the tip tracked"
    )
    page.get_by_role("button", name="target", exact=True).click()
    bd.wait_for(lambda: s.tool.mode == "target", 30, "the target click mode")
    now = engine.latest_sample().points[0]
    bd.close_notifications(page)
    bd.click_pixel(page, s, float(now[0]) - 10.0, float(now[1]) + 6.0)
    bd.wait_for(lambda: engine.goal is not None, 30, "SetTarget")
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Start", exact=True).click()
    bd.wait_for(lambda: engine.state is EngineState.CONVERGED, 150, "convergence on the LK tip")
    bd.screenshot(page, str(artifacts / "lk_picked.png"))
