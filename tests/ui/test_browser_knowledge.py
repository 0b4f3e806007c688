"""What the controller knows, in a real browser on a real-time session: the Ĵ arrows at the
tip, the phase lane beside the phase label, and the reached-region hint that holds a click
far outside it until the operator clicks there again.

Screenshots of each go to test-artifacts/ui/ (docs/screenshots/ has copies).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from app.ui import browser_driver as bd
from app.ui.overlay import JOINTS

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def app(tmp_path_factory, start_console):
    console_app = start_console(
        method="ddpmi", record=False, recordings=tmp_path_factory.mktemp("recordings")
    )
    yield console_app
    console_app.stop()


def _go(page, s, engine, u: float, v: float) -> None:
    """Click a target and wait until the loop has it (and runs)."""
    bd.close_notifications(page)
    bd.click_pixel(page, s, u, v)
    bd.wait_for(
        lambda: engine.goal is not None and abs(engine.goal.gamma_d[0] - u) < 0.5, 30, "the goal"
    )


def _wait_converged(engine, since_step: int, timeout_s: float = 120) -> None:
    """A ``converged`` event after ``since_step`` (CONVERGED itself may last a few steps)."""
    bd.wait_for(
        lambda: any(
            e.kind == "converged" and e.step >= since_step for e in engine.recent_events(200)
        ),
        timeout_s,
        "convergence",
    )


def _near(image: np.ndarray, colour, tol: int = 60) -> np.ndarray:
    return np.all(np.abs(image.astype(int) - np.asarray(colour)) < tol, axis=2)


def test_arrows_and_phase_lane_follow_the_learning(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Enable + home").click()
    bd.wait_for(lambda: engine.state.value == "HOMED", 30, "the arm to home")
    u, v = engine.parts.world.sample_target(np.random.default_rng(5))
    _go(page, s, engine, u, v)
    page.get_by_role("button", name="Start", exact=True).click()

    # the lane shows the learning phase, then the phases after it, in order
    def after_learning() -> list[str] | None:
        phases = lane_phases(page)
        if "learning" in phases and phases.index("learning") < len(phases) - 1:
            return phases
        return None

    phases = bd.wait_for(after_learning, 90, "a phase after learning in the lane")
    assert phases[-1] in ("converging", "contact", "converged"), phases

    # one arrow per joint at the tip, drawn into the image the browser shows
    def learnt_arrows():
        d = app.console.live.last_drawn
        if d is None or len(d[0].arrows) != 3:
            return None
        long = [j for j, (a, b) in enumerate(d[0].arrows) if np.hypot(*np.subtract(b, a)) > 8]
        return (d, long) if len(long) >= 2 else None

    (data, image), long = bd.wait_for(learnt_arrows, 90, "two arrows of a learnt Ĵ")
    tip = data.points[data.tip_index]
    assert all(np.allclose(a, tip) for a, _ in data.arrows)
    scale = app.console.live.scale
    x0, y0 = (int(max(0, tip[0] - 60) * scale), int(max(0, tip[1] - 60) * scale))
    crop = image[y0 : int((tip[1] + 60) * scale), x0 : int((tip[0] + 60) * scale)]
    assert all(_near(crop, JOINTS[j]).any() for j in long)
    bd.close_notifications(page)

    def shown_on_page() -> bool:
        """The page shows the colours of the long arrows around the tip (the browser gets a
        new frame at every camera frame: retried until a screenshot has them)."""
        got = learnt_arrows()
        if got is None:
            return False
        (now, _), joints = got
        page_px = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"))
        x, y = bd.pixel_to_page(page, s, *now.points[now.tip_index])
        around = page_px[max(0, int(y) - 70) : int(y) + 70, max(0, int(x) - 70) : int(x) + 70]
        return all(_near(around, JOINTS[j], 70).any() for j in joints)

    bd.wait_for(shown_on_page, 60, "the arrows on the page")
    bd.screenshot(page, str(artifacts / "jacobian_arrows.png"))
    _wait_converged(engine, 0)
    bd.wait_for(lambda: "converged" in lane_phases(page), 30, "the converged block in the lane")
    bd.screenshot(page, str(artifacts / "phase_lane.png"))


def lane_phases(page) -> list[str]:
    """The lane's blocks, read in one go (the status block is replaced at every tick)."""
    return page.eval_on_selector_all(
        "[data-phase-lane] [data-lane-phase]", "els => els.map(e => e.dataset.lanePhase)"
    )


def test_a_click_far_outside_the_reached_region_is_held_until_repeated(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    rng = np.random.default_rng(8)
    reach = app.console.live.reach
    for _ in range(4):  # a few reachable targets until the visited region has an area
        if reach.hull() is not None:
            break
        u, v = engine.parts.world.sample_target(rng)
        step = engine.latest.step
        _go(page, s, engine, u, v)
        _wait_converged(engine, step)
    hull = reach.hull()
    assert hull is not None, "the tip never covered an area"
    w, h = engine.parts.resolution
    corners = [(3.0, 3.0), (w - 4.0, 3.0), (3.0, h - 4.0), (w - 4.0, h - 4.0)]
    far = max(corners, key=lambda p: reach.outside_px(*p))
    assert reach.outside_px(*far) > reach.margin_px
    before = engine.goal
    bd.close_notifications(page)
    bd.click_pixel(page, s, *far)
    bd.wait_notification(page, "Far outside the reached region")
    drawn = app.console.live.last_drawn[0]
    assert drawn.reach is not None and len(drawn.reach) >= 3  # the outline is on the image
    bd.screenshot(page, str(artifacts / "reach_hint.png"), clean=False)
    assert engine.goal is before  # nothing was sent: nothing moves
    bd.close_notifications(page)
    bd.click_pixel(page, s, *far)  # the same click again: the operator means it
    bd.wait_for(
        lambda: engine.goal is not before and abs(engine.goal.gamma_d[0] - far[0]) < 0.5,
        30,
        "the confirmed far target",
    )
    page.get_by_role("button", name="Stop", exact=True).click()
