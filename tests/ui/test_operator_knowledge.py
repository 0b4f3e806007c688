"""What the controller knows, as the operator sees it (no browser): Ĵ arrows at the tip, the
phase lane, the reached region and the far-click warning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.ui.jacobian_arrows import ARROW_STEPS, MAX_ARROW_PX, jacobian_arrows
from app.ui.live_image import overlay_for
from app.ui.overlay import JOINTS, render_overlay
from app.ui.phase_lane import PhaseLane, lane_html
from app.ui.reach_hint import ReachHint
from tests.support.engines import build_engine


@pytest.fixture(scope="module")
def learnt():
    """A lockstep EndoWrist session run 40 steps towards a target: Ĵ is learnt."""
    engine = build_engine("endowrist5", "free", method="ddpmi")
    try:
        u, v = engine.parts.world.sample_target(np.random.default_rng(2))
        for cmd in (
            c.Enable(home=True, source="t"),
            c.SetTarget(u=float(u), v=float(v), source="t"),
            c.Start(source="t"),
        ):
            assert engine.submit_wait(cmd).ok
        for _ in range(40):
            engine.step()
        yield engine.snapshot(events=0)
    finally:
        engine.close()


def test_one_arrow_per_joint_from_the_tip_along_the_columns_of_j(learnt):
    snap = learnt
    arrows = jacobian_arrows(snap)
    jac = np.asarray(snap.latest.jacobian)
    tip = np.asarray(snap.latest.points)[snap.roles["tip"][0]]
    assert len(arrows) == len(snap.joint_names) == jac.shape[1]
    for j, (a, b) in enumerate(arrows):
        assert np.allclose(a, tip)
        want = jac[:2, j] * snap.controller_config.step_max[j] * ARROW_STEPS
        got = np.subtract(b, a)
        if np.hypot(*want) <= MAX_ARROW_PX:
            assert np.allclose(got, want)
        else:  # clipped, same direction
            assert np.isclose(np.hypot(*got), MAX_ARROW_PX) and np.dot(got, want) > 0


def test_arrows_are_drawn_on_the_live_image(learnt):
    snap = learnt
    data = overlay_for(snap, snap.sample, None)
    assert len(data.arrows) == 3
    frame = np.zeros((240, 320, 3), np.uint8)  # (the lockstep session renders no frame)
    with_arrows = render_overlay(frame, data, scale=2)
    without = render_overlay(frame, dataclasses.replace(data, arrows=()), scale=2)
    changed = np.any(with_arrows != without, axis=2)
    assert changed.sum() > 50
    for colour in JOINTS[:3]:  # each joint's colour is on the image
        assert np.any(np.all(np.abs(with_arrows.astype(int) - colour) < 40, axis=2) & changed)


def test_no_arrows_without_a_goal_or_a_step():
    engine = build_engine("endowrist5", "free")
    try:
        assert jacobian_arrows(engine.snapshot(events=0)) == ()
        assert engine.submit_wait(c.Enable(home=True, source="t")).ok
        engine.step()
        assert jacobian_arrows(engine.snapshot(events=0)) == ()  # no goal yet
        assert engine.state is EngineState.HOMED
    finally:
        engine.close()


def test_phase_lane_merges_steps_into_segments_and_renders_them():
    lane = PhaseLane(steps=100)
    for step, phase in [(1, "learning"), (5, "learning"), (9, "converging"), (9, "contact")]:
        lane.add(step, phase)
    lane.add(20, "converged")
    assert lane.segments() == (("learning", 5), ("converging", 4), ("converged", 11))
    html = lane_html(lane.segments())
    assert html.count("data-lane-phase=") == 3 and 'data-lane-phase="converging"' in html
    lane.add(500, "contact")  # older steps fall out of the window
    assert lane.segments() == (("contact", 1),)
    lane.add(3, "idle")  # a step back: a new session
    assert lane.segments() == (("idle", 1),)
    assert lane_html(()) == ""


def test_reach_hint_warns_once_for_a_far_click_and_lets_the_same_click_through():
    hint = ReachHint((320, 240))
    assert hint.check("gui:1", 300, 200, now=0.0) is None  # nothing seen yet: no hint
    for u in np.linspace(100, 180, 30):
        for v in (100, 140):
            hint.add(u, v)
    assert hint.hull() is not None and hint.outside_px(140, 120) == 0.0
    assert hint.check("gui:1", 150, 130, now=1.0) is None  # inside
    assert hint.check("gui:1", 200, 120, now=1.0) is None  # near: within the margin
    warning = hint.check("gui:1", 310, 20, now=2.0)
    assert warning is not None and "outside" in warning
    assert hint.check("gui:2", 310, 20, now=2.5) is not None  # another browser: its own
    assert hint.check("gui:1", 311, 21, now=3.0) is None  # the same click again: sent
    assert hint.check("gui:1", 311, 21, now=3.5) is not None  # a new click: warned again
    assert hint.check("gui:1", 311, 21, now=30.0) is not None  # too late to confirm
    hint.clear()
    assert hint.hull() is None


def test_a_thin_region_gives_no_hint():
    hint = ReachHint((320, 240))
    for u in np.linspace(100, 200, 50):
        hint.add(u, 120.0)  # a line: no area, nothing to judge by
    assert hint.hull() is None and hint.check("gui:1", 10, 10, now=0.0) is None
