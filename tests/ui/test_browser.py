"""The console in a real browser: headless Debian Chromium on a real-time simulated session.

One console (engine on the real-time MuJoCo simulator, recorder, API, viser GUI) serves
the whole module; the tests run in order and share it, as an operator's session would:
click a target, run to convergence, E-STOP, a second read-only browser, bad input, a
curvature goal on cm3, and the replay of the first session's recording.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from app.ui import browser_driver as bd

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


@pytest.fixture(scope="module")
def app(tmp_path_factory, free_port, start_console):
    console_app = start_console(
        rerun_port=free_port(),
        rerun_grpc_port=free_port(),
        recordings=tmp_path_factory.mktemp("recordings"),
    )
    yield console_app
    console_app.stop()


def _enable(page, engine) -> None:
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Enable + home").click()
    bd.wait_for(lambda: engine.state.value == "HOMED", 30, "the arm to be enabled and homed")


def _tip_after(world, dtheta: np.ndarray) -> tuple[float, float]:
    """Settled tip pixel after a slow move from home to home + ``dtheta``, simulated on
    a private copy of the physics (the live arm does not move)."""
    from sim.rollout import Rollout

    r = Rollout(world)
    r.move(world.home_position + dtheta, speed_fraction=0.3)
    r.settle(0.5)
    u, v = r.points()[world.feature_indices("tip")[0]]
    return float(u), float(v)


def _wait_converged(engine, since_step: int, timeout_s: float) -> float:
    """EDE of the first ``converged`` event after ``since_step`` (the CONVERGED state itself
    may last only a few steps: control resumes when EDE drifts past 2 ε)."""
    ev = bd.wait_for(
        lambda: next(
            (
                e
                for e in engine.recent_events(200)
                if e.kind == "converged" and e.step >= since_step
            ),
            None,
        ),
        timeout_s,
        "convergence",
    )
    return float(ev.data.get("ede", np.nan))


def test_click_sets_the_target_at_the_clicked_pixel(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    assert app.urls.gui.startswith("http://127.0.0.1:")
    for u, v in ((160.0, 120.0), (250.3, 200.7), (30.5, 180.25), (300.9, 20.1)):
        bd.close_notifications(page)
        bd.click_target(page, s, app.console, u, v)
        gu, gv = engine.goal.gamma_d
        assert abs(gu - u) <= 0.5 and abs(gv - v) <= 0.5, (gu, gv, u, v)
    page.screenshot(path=str(artifacts / "click_target.png"))


def test_waypoint_and_nogo_modes_send_what_was_clicked(app, ui):
    page, s = ui
    engine = app.engine
    bd.open_tab(page, "Goal")
    page.get_by_role("button", name="waypoints", exact=True).click()
    bd.wait_for(lambda: s.tool.mode == "waypoints", 30, "waypoint mode")
    for u, v in ((80.0, 190.0), (240.0, 200.0)):
        bd.close_notifications(page)
        n = len(s.tool.waypoints)
        bd.click_pixel(page, s, u, v)
        bd.wait_for(lambda n=n: len(s.tool.waypoints) == n + 1, 30, "a waypoint in the draft")
    page.get_by_role("button", name="Send waypoints").click()
    bd.wait_for(lambda: len(engine.waypoints) == 1, 30, "the waypoint list")
    assert (
        abs(engine.goal.gamma_d[0] - 80.0) <= 0.5
        and abs(engine.waypoints[0].gamma_d[1] - 200.0) <= 0.5
    )
    page.get_by_role("button", name="no-go", exact=True).click()
    bd.wait_for(lambda: s.tool.mode == "no-go", 30, "no-go mode")
    bd.close_notifications(page)
    bd.click_pixel(page, s, 150.0, 150.0)
    bd.wait_for(lambda: s.tool.corner is not None, 30, "the no-go region's first corner")
    bd.close_notifications(page)
    bd.click_pixel(page, s, 190.0, 210.0)
    bd.wait_for(lambda: len(engine.nogo) == 1, 30, "the no-go region")
    assert all(
        abs(a - b) <= 0.5 for a, b in zip(engine.nogo[0], (150.0, 150.0, 190.0, 210.0), strict=True)
    )
    page.get_by_role("button", name="Clear no-go regions").click()
    bd.wait_for(lambda: engine.nogo == (), 30, "cleared no-go regions")
    page.get_by_role("button", name="target", exact=True).click()
    bd.wait_for(lambda: s.tool.mode == "target", 30, "target mode")


def test_start_converges_while_plots_and_status_update(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    _enable(page, engine)
    # the tip where a bending-only move from home takes it (wrist pitch and yaw +0.45 rad, far
    # from every limit): a goal 25 px towards the image centre needed roll too, and a fresh
    # CI run's loop ended at a local minimum with pitch and roll at their limits (docs/method.md)
    u, v = _tip_after(engine.parts.world, np.array([0.45, 0.45, 0.0]))
    bd.close_notifications(page)
    bd.click_target(page, s, app.console, u, v)
    plots_before = s.panel.plot_updates
    start_step = engine.latest.step
    page.get_by_role("button", name="Start", exact=True).click()
    bd.wait_for(lambda: engine.state.value == "RUNNING", 30, "RUNNING")
    final = _wait_converged(engine, start_step, 90)
    assert final <= engine.controller_config.eps
    assert s.panel.plot_updates > plots_before + 10
    shown = lambda: int(page.locator("[data-status='step']").first.inner_text())  # noqa: E731
    bd.wait_for(lambda: shown() > start_step + 20, 30, "the status block to follow the steps")
    assert page.locator("[data-status='EDE']").first.inner_text().endswith(" px")
    t, ede, _ = app.console.series.arrays()
    ede = ede[np.isfinite(ede)]
    assert len(ede) > 10 and ede[0] > 3 * engine.controller_config.eps and ede.min() < ede[0] / 3
    bd.wait_notification(page, "converged")
    bd.screenshot(page, str(artifacts / "live_console.png"))


def test_escape_estop_halts_motion(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    rng = np.random.default_rng(11)
    start = np.asarray(engine.latest.theta)
    u, v = engine.parts.world.sample_target(rng)
    bd.close_notifications(page)
    bd.click_target(page, s, app.console, u, v)
    bd.wait_for(lambda: engine.state.value == "RUNNING", 30, "control to resume on the new target")
    bd.wait_for(lambda: np.max(np.abs(engine.latest.theta - start)) > 0.02, 30, "the arm to move")
    after = Records()  # every control step from the E-stop on
    page.locator("body").press("Escape")
    bd.wait_for(lambda: engine.estopped, 30, "the E-stop")
    engine.add_sink(after)
    try:  # 30 control periods, however long the machine takes for them
        bd.wait_for(lambda: len(after.recs) >= 30, 60, "control steps after the E-stop")
    finally:
        engine.remove_sink(after)
    recs = after.recs[2:]  # (the step running when the key was pressed may have sent one)
    assert all(not np.any(r.dtheta) for r in recs)  # nothing commanded: the setpoint is held
    assert all(np.array_equal(r.theta_cmd, recs[0].theta_cmd) for r in recs)
    settled = np.asarray([r.theta for r in recs[8:]])  # the motors stay where they stopped
    assert np.max(np.abs(settled - settled[0])) < 1e-3
    assert engine.state.value == "FAULT"
    bd.close_notifications(page)
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Start", exact=True).click()
    bd.wait_notification(page, "E-stop is active")
    assert engine.state.value == "FAULT"
    page.screenshot(path=str(artifacts / "estop.png"))
    _enable(page, engine)


def test_teleop_jog_moves_one_joint_within_its_step_bound(app, ui):
    page, s = ui
    engine = app.engine
    if engine.state.value != "HOMED":
        _enable(page, engine)
    bd.open_tab(page, "Run")
    page.get_by_text("Teleop jog").click()
    before = np.asarray(engine.latest.theta)
    bound = engine.controller_config.step_max[0]
    page.get_by_role("button", name="+", exact=True).first.click()
    bd.wait_for(lambda: engine.mode == "teleop", 30, "teleop mode")
    bd.wait_for(lambda: engine.latest.theta[0] - before[0] > 4 * bound, 30, "the jog of joint 0")
    moved = np.asarray(engine.latest.theta) - before
    assert moved[0] <= 5 * bound + 1e-3 and np.all(np.abs(moved[1:]) < bound)
    assert np.all(
        np.abs(engine.latest.dtheta) <= np.asarray(engine.controller_config.step_max) + 1e-12
    )
    page.get_by_role("button", name="autonomy", exact=True).click()
    bd.wait_for(lambda: engine.mode == "autonomy", 30, "back to autonomy")


def test_a_second_browser_is_read_only_until_handed_over(app, ui, chromium, artifacts):
    page, s = ui
    engine = app.engine
    known = {x.client.client_id for x in app.console.all_sessions()}
    page2 = bd.open_console(chromium, app.urls.gui)
    try:
        s2 = bd.session_for(app.console, known)
        bd.wait_view_settled(s2)
        bd.wait_for(
            lambda: "Read-only" in page2.locator("[data-role]").first.inner_text(),
            30,
            "read-only notice",
        )
        assert page2.get_by_role("button", name="Start", exact=True).is_disabled()
        assert page2.get_by_role("button", name="E-STOP").is_enabled()
        goal = engine.goal
        bd.close_notifications(page2)
        bd.click_pixel(page2, s2, 100.0, 100.0)
        bd.wait_notification(page2, "Read-only")
        assert engine.goal is goal
        page2.screenshot(path=str(artifacts / "read_only.png"))
        page2.get_by_role("button", name="Take control").click()
        bd.wait_for(lambda: engine.arbiter.holder == s2.source, 30, "the hand-over")
        bd.wait_for(
            lambda: page.get_by_role("button", name="Start", exact=True).is_disabled(),
            30,
            "the first browser to become read-only",
        )
        bd.wait_notification(page2, "took control")  # the hand-over notice, then clear them
        bd.close_notifications(page2)

        # beside the tip: inside the region it has reached (a click far outside is held)
        def finite_tip():  # a loaded tracker may miss the tip on one frame
            p = np.asarray(engine.latest.points)[engine.parts.roles["tip"][0]]
            return (float(p[0]), float(p[1])) if np.all(np.isfinite(p)) else None

        tip = bd.wait_for(finite_tip, 30, "the tip in view")
        try:
            bd.click_target(page2, s2, app.console, float(tip[0]) + 4.0, float(tip[1]) + 4.0)
        except TimeoutError as exc:
            page2.screenshot(path=str(artifacts / "read_only_click_failed.png"))
            raise AssertionError(
                f"{exc}; notices {bd.notifications(page2)}; events "
                f"{[e.message for e in engine.recent_events(8)]}"
            ) from None
        page2.get_by_role("button", name="Start", exact=True).click()
        bd.wait_for(lambda: engine.state.value == "RUNNING", 30, "the new operator's Start")
    finally:
        page2.context.close()
    # Deadman: the operator's browser went away while running -> paused, control freed.
    bd.wait_for(lambda: engine.state.value == "PAUSED", 30, "the pause on disconnect")
    bd.wait_for(lambda: engine.arbiter.holder is None, 30, "control to be freed")
    bd.wait_notification(page, "Control is free")
    page.get_by_role("button", name="Take control").click()
    bd.wait_for(lambda: engine.arbiter.holder == s.source, 30, "control back to the first browser")
    page.get_by_role("button", name="Stop", exact=True).click()
    bd.wait_for(lambda: engine.state.value == "HOMED", 30, "stopped")


def test_bad_input_is_refused_with_a_notice_and_changes_nothing(app, ui):
    page, s = ui
    engine = app.engine
    cfg = engine.controller_config
    bd.open_tab(page, "Params")
    bd.close_notifications(page)
    bd.fill(page, "Δθmax per joint", "0.01, abc, 0.02")
    page.get_by_role("button", name="Apply parameters").click()
    assert "is not a number" in bd.wait_notification(page, "Parameters refused")
    assert engine.controller_config is cfg
    bd.fill(page, "Δθmax per joint", ", ".join(f"{x:g}" for x in cfg.step_max))
    bd.fill(page, "β (Broyden rate)", "0.5")
    page.get_by_role("button", name="Apply parameters").click()
    bd.wait_for(lambda: engine.controller_config.beta == 0.5, 30, "β applied")
    bd.wait_for(
        lambda: page.locator("[data-param='β']").first.inner_text() == "0.5",
        30,
        "the current β shown",
    )
    bd.close_notifications(page)
    plane = app.console.live.plane
    x, y = bd.pixel_to_page(page, s, 100.0, plane.resolution[1] + 20.0)  # below the image
    page.mouse.click(int(x), int(y))
    bd.wait_notification(page, "Click inside the camera image")
    bd.close_notifications(page)
    # Rapid clicks (away from the notification corner): noticed, and the newest one counts.
    # On a loaded machine clicks sent back to back may reach the server further apart than
    # the 0.5 s default, so this console calls any two clicks within a minute rapid.
    gui_before = app.console.gui
    app.console.gui = dataclasses.replace(gui_before, rapid_click_s=60.0)
    spots = [bd.pixel_to_page(page, s, 200.0 + 10 * k, 180.0) for k in range(4)]
    notices = s.rapid_notices
    for x, y in spots:  # back to back: each reaches the server, in order
        page.mouse.click(int(x), int(y))
    bd.wait_for(lambda: s.rapid_notices > notices, 30, "the server to notice the rapid clicks")
    app.console.gui = gui_before
    bd.wait_notification(page, "Rapid clicks")
    bd.wait_for(lambda: abs(engine.goal.gamma_d[0] - 230.0) <= 1.0, 30, "the newest click's target")
    page.locator("body").press("Escape")  # leave the arm holding for the session change
    bd.wait_for(lambda: engine.estopped, 30, "E-stop")


def test_curvature_goal_converges_on_cm3(app, ui, artifacts):
    page, s = ui
    engine = app.engine
    bd.open_tab(page, "Session")
    bd.choose(page, "Robot", "cm3")
    page.get_by_role("button", name="Load session").click()
    bd.wait_for(lambda: engine.parts.robot == "cm3", 30, "the cm3 session")
    s = bd.wait_for(
        lambda: next(
            (x for x in app.console.all_sessions() if x.source == s.source and x.panel), None
        ),
        10,
        "the rebuilt GUI",
    )
    bd.wait_for(lambda: page.get_by_role("tab", name="Goal").count() > 0, 30, "the rebuilt panel")
    _enable(page, engine)
    radius = 300.0  # the paper's radius: reached from the home pose in a few seconds
    bd.open_tab(page, "Goal")
    bd.fill(page, "Value", f"{radius:.1f}")
    assert engine.goal is None  # typing sends nothing: the form commits on Apply
    page.get_by_role("button", name="Apply curvature").click()
    bd.wait_for(
        lambda: engine.goal is not None and engine.goal.kind == "radius", 30, "the radius goal"
    )
    assert abs(engine.goal.gamma_d[0] - round(radius, 1)) < 1e-9
    bd.open_tab(page, "Run")
    start_step = engine.latest.step
    page.get_by_role("button", name="Start", exact=True).click()
    assert _wait_converged(engine, start_step, 60) <= engine.controller_config.eps
    assert app.console.live.frames_sent > 0
    bd.screenshot(page, str(artifacts / "curvature_mode.png"))
    page.locator("body").press("Escape")


def test_a_recording_replays_in_the_console(app, ui, artifacts):
    page, s = ui
    s = next(x for x in app.console.all_sessions() if x.source == s.source)
    bd.open_tab(page, "Replay")
    page.get_by_role("button", name="Refresh list").click()
    first = sorted(p.name for p in app.cfg.recordings.iterdir() if "endowrist5" in p.name)[0]
    bd.choose(page, "Recording", first)
    page.get_by_role("button", name="Open for replay").click()
    bd.wait_for(lambda: s.replay is not None, 120, "the recording to load")
    assert s.replay.data.length > 100 and len(s.replay.data.frames) > 100
    page.get_by_role("button", name="Play", exact=True).click()
    bd.wait_for(lambda: s.replay.frames_shown > 15, 60, "replayed frames")
    bd.wait_for(lambda: page.locator("[data-replay]").count() > 0, 30, "the replay status")
    k1 = s.replay.cursor.index
    bd.wait_for(lambda: s.replay.cursor.index > k1, 20, "the cursor to move while playing")
    page.get_by_role("button", name="Pause", exact=True).click()
    bd.wait_for(lambda: not s.replay.cursor.playing, 30, "pause")
    k2 = s.replay.cursor.index
    time.sleep(0.4)
    assert s.replay.cursor.index == k2
    # Scrub (what the slider's callback does) to where the first run converged.
    best = int(np.nanargmin(s.replay.data.ede))
    s.replay.seek(best)
    bd.wait_for(
        lambda: page.locator(f"[data-replay='{best}']").count() > 0, 30, "the scrubbed step"
    )
    assert s.replay.data.overlay_at(best).target is not None
    bd.screenshot(page, str(artifacts / "replay.png"))
    page.get_by_role("button", name="Back to live").click()
    bd.wait_for(lambda: s.replay is None, 30, "back to live")


class Records:
    """An engine sink keeping every step record written to it (from the control thread)."""

    def __init__(self) -> None:
        self.recs: list = []

    def write(self, rec) -> None:
        self.recs.append(rec)
