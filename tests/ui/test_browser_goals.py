"""Shape and path goals from a real browser: a mixed goal with its fitted arc, a drawn path followed.

One console (real-time MuJoCo EndoWrist, no recorder) and one headless Chromium page serve
the module; the tests run in order as an operator would: a mixed goal (tip clicked, radius
and weight applied), then a path drawn by clicks, sent, and followed after Start, then path
files saved (download) and loaded (upload).
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from app.backend.goals.paths import parse_path
from app.control.shape_features import KPX
from app.ui import browser_driver as bd
from app.ui import overlay as ov

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]


@pytest.fixture(scope="module")
def app(start_console):
    console_app = start_console(record=False)
    yield console_app
    console_app.stop()


@pytest.fixture(scope="module")
def ui(app, chromium, operator):
    page, session = operator(app, chromium)
    bd.open_tab(page, "Goal")
    yield page, session
    page.context.close()


def drawn_after(live, encoded: int, timeout_s: float = 30.0, until=None):
    """``(overlay data, image)`` of an image drawn after ``encoded`` images (and, with
    ``until``, the first such one whose overlay data satisfy it: the GUI thread updates the
    draft and the engine's goal at different moments)."""
    bd.wait_for(
        lambda: live.frames_encoded > encoded and (until is None or until(live.last_drawn[0])),
        timeout_s,
        "a newly drawn image",
    )
    return live.last_drawn


def share_coloured(img: np.ndarray, pts: np.ndarray, colour, scale: int, r: int = 2) -> float:
    """Share of ``pts`` (camera px) with ``colour`` within ``r`` px in the upscaled ``img``."""
    hits = 0
    for u, v in np.asarray(pts, dtype=float):
        x, y = round(u * scale), round(v * scale)
        patch = img[max(0, y - r) : y + r + 1, max(0, x - r) : x + r + 1].reshape(-1, 3)
        hits += bool(np.any(np.all(np.abs(patch.astype(int) - colour) < 40, axis=1)))
    return hits / max(1, len(pts))


def set_click_mode(page, s, mode: str) -> None:
    page.get_by_role("button", name=mode, exact=True).click()
    bd.wait_for(lambda: s.tool.mode == mode, 30, f"click mode {mode}")


def test_a_mixed_goal_from_the_gui_reaches_the_engine_and_its_arc_is_drawn(app, ui, artifacts):
    page, s = ui
    engine, live = app.engine, app.console.live
    set_click_mode(page, s, "mixed")
    tip = np.asarray(engine.latest_sample().points[engine.parts.roles["tip"][0]])
    u, v = float(tip[0]) - 6.3, float(tip[1]) - 3.7
    bd.close_notifications(page)
    bd.click_pixel(page, s, u, v)
    bd.wait_for(lambda: s.tool.mixed_tip is not None, 30, "the mixed tip in the draft")
    mu, mv = s.tool.mixed_tip
    assert abs(mu - u) <= 0.5 and abs(mv - v) <= 0.5
    field = bd.field(page, "Tip (u, v) px")
    bd.wait_for(lambda: field.input_value() == f"{mu:.2f}, {mv:.2f}", 30, "the tip in the form")
    bd.fill(page, "Radius (px)", "250")
    bd.fill(page, "Curvature weight w", "4")
    page.wait_for_timeout(300)
    assert engine.goal is None  # typing sends nothing: the form commits on Apply
    page.get_by_role("button", name="Apply mixed goal").click()
    bd.wait_for(lambda: engine.goal is not None and engine.goal.kind == "mixed", 30, "SetMixed")
    gu, gv, kappa = engine.goal.gamma_d
    assert (gu, gv) == pytest.approx((mu, mv), abs=0.005)  # what the form shows (2 decimals)
    assert kappa == pytest.approx(KPX / 250.0) and engine.goal.weights == (1.0, 1.0, 4.0)
    data, img = drawn_after(live, live.frames_encoded, until=lambda d: len(d.arcs) == 1)
    assert len(data.arcs) == 1 and data.target == (gu, gv)
    # The arc through the curvature points, and the tip target's cross, are in the pixels.
    assert share_coloured(img, data.arcs[0], ov.ARCS[0], live.scale) > 0.8
    assert share_coloured(img, [(gu, gv)], ov.TARGET, live.scale) == 1.0
    bd.wait_for(
        lambda: "R " in page.locator("[data-status='fit']").first.inner_text(), 30, "the fit"
    )
    bd.screenshot(page, str(artifacts / "mixed_goal.png"))


def test_a_drawn_path_is_sent_as_setpath_and_followed(app, ui, artifacts):
    page, s = ui
    engine, live = app.engine, app.console.live
    bd.open_tab(page, "Run")
    page.get_by_role("button", name="Enable + home").click()
    bd.wait_for(lambda: engine.state.value == "HOMED", 30, "the arm to be enabled and homed")
    bd.open_tab(page, "Goal")
    set_click_mode(page, s, "path")
    # A short hook towards more bend (inside the EndoWrist's image workspace from home).
    tip = np.asarray(engine.latest_sample().points[engine.parts.roles["tip"][0]])
    clicks = [tip + d for d in ((-8.0, -4.0), (-14.0, -10.0), (-20.0, -6.0))]
    for k, (u, v) in enumerate(clicks):
        bd.close_notifications(page)
        bd.click_pixel(page, s, u, v)
        bd.wait_for(lambda k=k: len(s.tool.path) == k + 1, 30, f"path point {k + 1}")
    drawn = np.asarray(s.tool.path.points)
    assert np.abs(drawn - np.asarray(clicks)).max() <= 0.5
    data, img = drawn_after(
        live, live.frames_encoded, until=lambda d: d.draft_path and len(d.draft) == len(clicks)
    )
    assert data.draft_path and share_coloured(img, data.draft, ov.DRAFT, live.scale) == 1.0
    bd.fill(page, "Speed (px/s)", "5")
    page.wait_for_timeout(300)
    assert engine.path is None
    page.get_by_role("button", name="Send path").click()
    bd.wait_for(lambda: engine.path is not None, 30, "SetPath")
    lengths = np.linalg.norm(np.diff(drawn, axis=0), axis=1)
    assert np.allclose(engine.path.points, drawn)
    assert np.allclose(engine.path.times, np.concatenate([[0.0], np.cumsum(lengths)]) / 5.0)
    # accepted: the draft is cleared (by the GUI thread, after the engine took the path)
    bd.wait_for(lambda: len(s.tool.path) == 0, 30, "the sent draft to be cleared")
    assert engine.path_dynamic
    data, img = drawn_after(
        live, live.frames_encoded, until=lambda d: d.path is not None and not d.draft
    )
    p = engine.path.points  # along its segments (the start is under the target's cross)
    along = [a + f * (b - a) for a, b in zip(p[:-1], p[1:], strict=True) for f in (0.3, 0.5, 0.7)]
    assert share_coloured(img, along, ov.PATH, live.scale) == 1.0
    trail = Trail(engine)  # (measured tip, moving goal) of every control step while following
    engine.add_sink(trail)
    try:
        bd.open_tab(page, "Run")
        page.get_by_role("button", name="Start", exact=True).click()
        bd.wait_for(lambda: engine.path_phase == "follow", 60, "the approach to the path's start")
        data, _ = drawn_after(
            live, live.frames_encoded, until=lambda d: d.path is not None and d.target is not None
        )
        assert data.path is not None and data.target is not None  # the moving goal on its route
        status = page.locator("[data-status='path']").first
        bd.wait_for(lambda: "RMS" in status.inner_text(), 30, "the tracking error in the status")
        bd.wait_for(lambda: engine.path_phase == "done", 120, "the end of the path")
    finally:
        engine.remove_sink(trail)
    # Followed: the goal ran the route from start to end and the tip went along with it. How
    # closely is a figure (the status line, `ddpmi bench`), not a threshold a load can break.
    assert engine.tracking_measured.as_dict()["n"] > 20
    tips, goals = np.asarray(trail.tips), np.asarray(trail.goals)
    length = float(lengths.sum())
    at_goal, at_tip = arc_position(goals, p), arc_position(tips, p)
    assert at_goal[0] < 0.25 * length and at_goal[-1] > 0.75 * length
    quarter = max(1, len(tips) // 4)
    # the tip went forward along the route (how far, on a loaded machine, is a figure)
    assert np.median(at_tip[-quarter:]) > np.median(at_tip[:quarter])
    assert distance_to_path(tips, p).max() < length  # along the route, never lost
    # the goal stays at the route's end and the loop keeps going for it (it converges there
    # on an idle machine; within how long is load, not behaviour: no wait on CONVERGED here)
    goal = engine.goal
    assert goal is not None and np.allclose(goal.gamma_d, drawn[-1], atol=0.5)
    assert engine.state.value in ("RUNNING", "CONVERGED")
    bd.wait_for(lambda: status.inner_text().startswith("done"), 30, "the final figures shown")
    bd.screenshot(page, str(artifacts / "path_follow.png"))
    page.locator("body").press("Escape")


class Trail:
    """An engine sink keeping the measured tip and the goal of each step of the path's follow
    phase (written from the control thread; read after it is removed)."""

    def __init__(self, engine) -> None:
        self.engine, self.tips, self.goals = engine, [], []

    def write(self, rec) -> None:
        if self.engine.path_phase == "follow" and np.isfinite(rec.gamma).all():
            self.tips.append(np.array(rec.gamma[:2], float))
            self.goals.append(np.array(rec.gamma_d[:2], float))


def _project(points: np.ndarray, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length of the nearest point of the polyline ``path`` and the distance to it, px."""
    a, b = path[:-1], path[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    f = np.clip(np.einsum("nkd,kd->nk", points[:, None] - a, seg) / seg_len**2, 0.0, 1.0)
    near = a + f[..., None] * seg
    dist = np.linalg.norm(points[:, None] - near, axis=2)
    k = dist.argmin(axis=1)
    rows = np.arange(len(points))
    return start[k] + f[rows, k] * seg_len[k], dist[rows, k]


def arc_position(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    return _project(points, path)[0]


def distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    return _project(points, path)[1]


def test_path_files_download_and_upload_through_the_browser(app, ui, tmp_path):
    page, s = ui
    engine = app.engine
    bd.open_tab(page, "Goal")
    with page.expect_download() as download:  # the draft is empty: the path just followed
        page.get_by_role("button", name="Save path file").click()
    saved = parse_path(pathlib.Path(download.value.path()).read_text(), "csv")
    assert np.allclose(saved.points, engine.path.points, atol=1e-3)
    assert np.allclose(saved.times, engine.path.times, atol=1e-4)
    mine = tmp_path / "mine.csv"
    mine.write_text("# a hook\nt_s,u,v\n0,150,100\n2.5,170,100\n4,170,120\n")
    page.locator("input[type=file]").first.set_input_files(str(mine))
    # the upload handler loads the draft, then switches the click mode: wait for both
    bd.wait_for(
        lambda: len(s.tool.path) == 3 and s.tool.mode == "path", 30, "the uploaded path draft"
    )
    assert s.tool.path.times(5.0).tolist() == [0.0, 2.5, 4.0]
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,u,v\n0,150,100\n0,170,100\n")
    page.locator("input[type=file]").first.set_input_files(str(bad))
    assert "increase strictly" in bd.wait_notification(page, "Path file refused")
    assert len(s.tool.path) == 3  # the refused file changed nothing
