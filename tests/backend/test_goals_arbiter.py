"""Goal validation, control arbitration, recordings-folder safety and bind warnings."""

from __future__ import annotations

import json
import math

import pytest

from app.backend.api.netsafety import is_loopback, warn_if_public
from app.backend.engine import commands as c
from app.backend.engine.arbiter import Arbiter, ControlDenied
from app.backend.goals.goal import GoalError, curvature_goal, target_goal, waypoint_goals
from app.backend.recording.index import (
    RecordingNameError,
    list_recordings,
    recording_info,
    resolve_recording,
)

RES = (320, 240)


@pytest.mark.parametrize("u,v", [(-1, 10), (320, 10), (10, 240), (math.nan, 5), (5, math.inf)])
def test_target_outside_image_or_not_finite_is_refused(u, v):
    with pytest.raises(GoalError, match="target"):
        target_goal(u, v, RES)


def test_target_and_waypoints():
    g = target_goal(0.0, 239.5, RES)
    assert g.kind == "target" and g.role == "tip" and g.gamma_d == (0.0, 239.5)
    goals = waypoint_goals([(1, 2), (3, 4)], RES)
    assert [w.gamma_d for w in goals] == [(1.0, 2.0), (3.0, 4.0)]
    with pytest.raises(GoalError, match="waypoint 1"):
        waypoint_goals([(1, 2), (400, 4)], RES)
    with pytest.raises(GoalError):
        waypoint_goals([], RES)


def test_curvature_goal_kappa_becomes_radius():
    assert curvature_goal(radius_px=300).gamma_d == (300.0,)
    g = curvature_goal(kappa=1 / 250)
    assert g.kind == "radius" and g.gamma_d[0] == pytest.approx(250)
    for bad in ({}, {"radius_px": 1, "kappa": 1}, {"radius_px": -3}, {"kappa": math.nan}):
        with pytest.raises(GoalError):
            curvature_goal(**bad)


def test_one_source_controls_at_a_time():
    arb = Arbiter()
    arb.check(c.SetTarget(u=1, v=1, source="gui:a"))
    assert arb.holder == "gui:a"
    with pytest.raises(ControlDenied, match="read-only"):
        arb.check(c.Start(source="gui:b"))
    arb.check(c.EStop(source="gui:b"))  # E-stop from anyone
    with pytest.raises(ControlDenied):
        arb.acquire("gui:b", force=False)
    assert "took control" in arb.acquire("gui:b", force=True)
    arb.check(c.Start(source="gui:b"))
    arb.forget("gui:b")
    assert arb.holder is None


def test_recordings_folder_rejects_traversal(tmp_path):
    root = tmp_path / "recordings"
    (root / "2026-01-01T000000Z-cm3-free").mkdir(parents=True)
    (root / "2026-01-01T000000Z-cm3-free" / "manifest.json").write_text(
        json.dumps({"robot": "cm3"})
    )
    (tmp_path / "secret").mkdir()
    for bad in ("..", "../secret", "/etc", "a/b", "", ".hidden", "x\x00y"):
        with pytest.raises(RecordingNameError):
            resolve_recording(root, bad)
    (root / "link").symlink_to(tmp_path / "secret")
    with pytest.raises(RecordingNameError):
        resolve_recording(root, "link")
    with pytest.raises(FileNotFoundError):
        resolve_recording(root, "nope")
    info = recording_info(root, "2026-01-01T000000Z-cm3-free")
    assert info["manifest"] == {"robot": "cm3"} and info["files"] == ["manifest.json"]
    assert [r["name"] for r in list_recordings(root)] == ["2026-01-01T000000Z-cm3-free"]


def test_bind_warning(capsys):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0")
    assert warn_if_public("API", "127.0.0.1") is False
    assert warn_if_public("API", "0.0.0.0") is True
    assert "WARNING" in capsys.readouterr().err
