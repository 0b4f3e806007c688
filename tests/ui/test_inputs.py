"""What the GUI sends for each input, and how it refuses bad input (no browser needed)."""

from __future__ import annotations

import math

import pytest

from app.backend.engine import commands as c
from app.ui.clicks import MAX_WAYPOINTS, ClickTool
from app.ui.panels.params import params_command, parse_step_max
from app.ui.panels.run import jog_delta
from app.ui.panels.session import session_command
from app.ui.panels.shape import CURVATURE_UNITS, curvature_command
from app.ui.pixel import PixelHit

IN = PixelHit(100.5, 50.25, True)


def test_target_mode_sends_the_clicked_pixel():
    out = ClickTool("gui:1").click(IN, ())
    assert out.command == c.SetTarget(u=100.5, v=50.25, source="gui:1") and out.notice is None


@pytest.mark.parametrize("hit", [None, PixelHit(-3.0, 10.0, False), PixelHit(10.0, 240.0, False)])
def test_a_click_outside_the_image_sends_nothing_and_says_so(hit):
    tool = ClickTool("gui:1", mode="waypoints")
    out = tool.click(hit, ())
    assert out.command is None and "inside the camera image" in out.notice
    assert tool.waypoints == []


def test_waypoints_collect_in_order_and_go_out_together():
    tool = ClickTool("gui:2")
    assert tool.send_waypoints().command is None  # nothing drafted yet
    tool.set_mode("waypoints")
    for u in (10.0, 20.0, 30.0):
        assert tool.click(PixelHit(u, 5.0, True), ()).command is None
    assert tool.draft() == ((10.0, 5.0), (20.0, 5.0), (30.0, 5.0))
    cmd = tool.send_waypoints().command
    assert cmd == c.SetWaypoints(points=((10.0, 5.0), (20.0, 5.0), (30.0, 5.0)), source="gui:2")
    tool.waypoints[:] = [(1.0, 1.0)] * MAX_WAYPOINTS
    assert "At most" in tool.click(IN, ()).notice


def test_two_clicks_draw_a_nogo_rectangle_added_to_the_existing_ones():
    tool = ClickTool("gui:3", mode="no-go")
    first = tool.click(PixelHit(80.0, 60.0, True), ())
    assert first.command is None and tool.draft() == ((80.0, 60.0),)
    existing = ((0.0, 0.0, 10.0, 10.0),)
    out = tool.click(PixelHit(40.0, 90.0, True), existing)
    assert out.command == c.SetNoGo(rects=(existing[0], (40.0, 60.0, 80.0, 90.0)), source="gui:3")
    assert tool.corner is None
    tool.click(PixelHit(5.0, 5.0, True), ())
    assert "under 1 px" in tool.click(PixelHit(5.5, 50.0, True), ()).notice
    with pytest.raises(ValueError, match="click mode"):
        tool.set_mode("lasso")


def test_parameters_are_parsed_and_bad_fields_are_named():
    good = {
        "beta": 0.5,
        "j0_mode": "ones",
        "j0_scale": 10.0,
        "step_max": "0.01, 0.02,0.03",
        "eps_px": 1.5,
        "filter_lambda": 2.0,
    }
    cmd = params_command(good, 3, "gui:1")
    assert cmd == c.SetParams(
        beta=0.5,
        j0_mode="ones",
        j0_scale=10.0,
        step_max=(0.01, 0.02, 0.03),
        eps_px=1.5,
        filter_lambda=2.0,
        source="gui:1",
    )
    for key, bad, msg in [
        ("beta", 1.5, "beta must be in"),
        ("beta", "abc", "beta must be a number"),
        ("step_max", "0.01, x, 1", "'x' is not a number"),
        ("step_max", "0.01, 0.01", "need 3"),
        ("step_max", "0.1,-1,1", "> 0"),
        ("filter_lambda", 0.0, "filter_lambda must be in (0"),
        ("j0_scale", 0.0, "non-zero"),
        ("j0_mode", "magic", "j0_mode"),
        ("eps_px", math.nan, "eps_px must be in"),
    ]:
        with pytest.raises(ValueError, match=msg.replace("(", r"\(")):
            params_command({**good, key: bad}, 3, "gui:1")
    assert parse_step_max("1;2;3", 3) == (1.0, 2.0, 3.0)


def test_curvature_goal_from_radius_or_kappa_with_range_checks():
    assert curvature_command(CURVATURE_UNITS[0], 300.0, "s") == c.SetCurvature(
        radius_px=300.0, source="s"
    )
    assert curvature_command(CURVATURE_UNITS[1], 0.004, "s") == c.SetCurvature(
        kappa=0.004, source="s"
    )
    for unit, value in [
        (CURVATURE_UNITS[0], 1.0),
        (CURVATURE_UNITS[0], "big"),
        (CURVATURE_UNITS[1], 5.0),
        (CURVATURE_UNITS[0], math.inf),
        ("furlongs", 300.0),
    ]:
        with pytest.raises(ValueError):
            curvature_command(unit, value, "s")


def test_session_choice_and_jog_size_are_validated():
    assert session_command("cm3", "free", "  ", 3.0, "s") == c.ChooseSession(
        robot="cm3", scene="free", seed=3, source="s"
    )
    assert session_command("cm3", "free", "/x/y.toml", 0, "s").scene == "/x/y.toml"
    for robot, seed in [("ur5", 0), ("cm3", -1), ("cm3", 1.5), ("cm3", "one")]:
        with pytest.raises(ValueError):
            session_command(robot, "free", "", seed, "s")
    assert jog_delta(5, 0.01, -1) == pytest.approx(-0.05)
    for k in (0.0, 100.0, "x", math.nan):
        with pytest.raises(ValueError, match="jog size"):
            jog_delta(k, 0.01, 1)
