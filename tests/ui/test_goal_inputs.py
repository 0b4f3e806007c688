"""The Goal tab's S-shape, mixed, sensor and path inputs: what they send, what they refuse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.backend.engine import commands as c
from app.backend.goals.paths import PathError, circle_path, parse_path
from app.ui.clicks import ClickTool
from app.ui.panels.path import MAX_UPLOAD_BYTES, parse_upload, path_csv
from app.ui.panels.sensor import sensor_command
from app.ui.panels.shape import mixed_command, s_shape_command
from app.ui.path_draft import MAX_PATH_POINTS, PathDraft
from app.ui.pixel import PixelHit

RES = (320, 240)


def test_s_shape_takes_signed_radii_and_straight_segments():
    assert s_shape_command("300", " -250.5 ", "s") == c.SetShape(radii=(300.0, -250.5), source="s")
    assert s_shape_command("inf", "Straight", "s").radii == (math.inf, math.inf)
    assert s_shape_command("-inf", "5", "s").radii == (-math.inf, 5.0)
    for r1, r2, msg in [
        ("abc", "300", "R1 must be a number"),
        ("300", "4.9", "R2 must have"),
        ("nan", "300", "R1 must have"),
        ("", "300", "R1 must be"),
    ]:
        with pytest.raises(ValueError, match=msg):
            s_shape_command(r1, r2, "s")


def test_mixed_goal_needs_a_tip_in_the_image_a_radius_and_a_weight_in_range():
    cmd = mixed_command("100.25, 80.5", 250.0, 4.0, RES, "s")
    assert cmd == c.SetMixed(u=100.25, v=80.5, radius_px=250.0, curvature_weight=4.0, source="s")
    for tip, radius, weight, msg in [
        ("", 300, 2, "click the tip"),
        ("100", 300, 2, "click the tip"),
        ("320, 10", 300, 2, "outside"),
        ("10, -1", 300, 2, "outside"),
        ("10, 10", 4.0, 2, "radius must be"),
        ("10, 10", "x", 2, "numbers"),
        ("10, 10", 300, 0.4, "weight must be"),
        ("10, 10", 300, 9, "weight"),
    ]:
        with pytest.raises(ValueError, match=msg):
            mixed_command(tip, radius, weight, RES, "s")


def test_sensor_target_is_checked_before_it_is_sent():
    assert sensor_command(1, -2.5, 3, 0.3, "s") == c.SetSensorTarget(
        x=1.0, y=-2.5, z=3.0, eps=0.3, source="s"
    )
    for args, msg in [
        (("a", 0, 0, 0.25), "must be numbers"),
        ((math.inf, 0, 0, 0.25), "finite"),
        ((2000, 100, 0, 0.25), "range"),
        ((0, 0, 0, 0.0), "ε must be"),
    ]:
        with pytest.raises(ValueError, match=msg):
            sensor_command(*args, "s")


def test_clicked_path_is_timed_by_its_length_at_the_chosen_speed():
    tool = ClickTool("gui:1", mode="path")
    for u, v in ((10.0, 10.0), (13.0, 14.0), (13.6, 14.0), (13.0, 24.0)):  # 5, 0.6, ~10 px
        assert tool.click(PixelHit(u, v, True), ()).command is None
    assert tool.click(PixelHit(13.1, 24.2, True), ()).notice.startswith("Same point")
    assert tool.draft() == ((10.0, 10.0), (13.0, 14.0), (13.6, 14.0), (13.0, 24.0))
    rows = tool.path.rows(2.0)
    t = [r[0] for r in rows]
    assert t == pytest.approx([0.0, 2.5, 2.8, 2.8 + math.hypot(0.6, 10.0) / 2.0])
    assert [r[1:] for r in rows] == list(tool.draft())
    assert "4 points drawn" in tool.path.summary(2.0) and "bad speed" in tool.path.summary(0)
    for speed in (0.0, "fast", 1e3, math.nan):
        with pytest.raises(ValueError, match="path speed"):
            tool.path.rows(speed)
    tool.path.clear()
    tool.path.add(1.0, 1.0)
    with pytest.raises(ValueError, match="at least two points"):
        tool.path.rows(5.0)
    tool.path.points = [(float(k), 0.0) for k in range(MAX_PATH_POINTS)]
    assert "at most" in tool.click(PixelHit(300.0, 200.0, True), ()).notice


def test_a_loaded_path_keeps_its_times_and_clicks_extend_it():
    draft = PathDraft()
    draft.load(circle_path((160.0, 120.0), 10.0, 8.0, samples_per_turn=8))
    assert draft.times(5.0)[-1] == pytest.approx(8.0) and "from a file" in draft.summary(5.0)
    draft.add(170.0, 130.0)  # 10 px from the circle's end (170, 120), at 5 px/s
    assert draft.times(5.0)[-1] == pytest.approx(10.0)
    mm = PathDraft()
    mm.load(parse_path("t_s,x,y,z\n0,1,2,3\n1,1,2,4\n", "csv"))
    assert mm.rows(5.0) == ((0.0, 1.0, 2.0, 3.0), (1.0, 1.0, 2.0, 4.0))
    with pytest.raises(ValueError, match="3-D"):
        mm.add(1.0, 1.0)
    tool = ClickTool("gui:1", mode="path", path=mm)
    assert tool.draft() == ()  # a mm path is not drawn over the image


def test_mixed_click_mode_keeps_the_tip_and_sends_nothing():
    tool = ClickTool("gui:1", mode="mixed")
    out = tool.click(PixelHit(50.5, 60.25, True), ())
    assert out.command is None and "Apply mixed goal" in out.notice
    assert tool.mixed_tip == (50.5, 60.25) and tool.draft() == ((50.5, 60.25),)


def test_path_files_upload_and_download_in_the_backend_formats():
    path = circle_path((160.0, 120.0), 10.0, 8.0, samples_per_turn=8)
    text = path_csv(path)
    back = parse_upload("mine.csv", text)
    assert np.allclose(back.points, path.points, atol=1e-3) and np.allclose(back.times, path.times)
    js = parse_upload("p.JSON", b'{"units": "px", "points": [[0, 1, 2], [1, 3, 4]]}')
    assert js.duration_s == 1.0
    for name, content, msg in [
        ("p.txt", text, "end in .csv or .json"),
        ("p.csv", b"\xff\xfe", "not UTF-8"),
        ("p.csv", b"t_s,u,v\n0,1,1\n0,2,2\n", "increase strictly"),
        ("p.csv", b"x" * (MAX_UPLOAD_BYTES + 1), "larger than"),
    ]:
        with pytest.raises(PathError, match=msg):
            parse_upload(name, content)
