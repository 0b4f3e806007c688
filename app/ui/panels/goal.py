"""The *Goal* tab: what a click on the image does, the shape goals and the moving target.

Click modes (:mod:`app.ui.clicks`): target, waypoints, no-go, the mixed goal's tip, path
vertices. Below them the shape-goal forms (:mod:`app.ui.panels.shape`) and the path folder
(:mod:`app.ui.panels.path`). In a 3-D sensor session the image is not clickable: the tab
offers the sensor-goal form (:mod:`app.ui.panels.sensor`) and path files instead.
"""

from __future__ import annotations

from typing import Any

import viser

from app.backend.engine import commands as c
from app.ui.clicks import CLICK_MODES
from app.ui.client import ClientSession
from app.ui.panels.path import build_path_section
from app.ui.panels.sensor import build_sensor_section
from app.ui.panels.shape import build_shape_section

_HELP = (
    "Click the camera image: **target** sets the tip's goal; **waypoints** collects "
    "targets visited in order; **no-go** takes two opposite corners; **mixed** picks the "
    "tip of a mixed goal; **path** adds a vertex of a moving target's path; **points** picks "
    "the feature points LK tracks, base to tip (1: a target, 3: curvature, 5: S-shape)."
)


def _mode_text(mode: str) -> str:
    return f"Clicks set: **{mode}**"


def _click_modes(gui: viser.GuiApi, s: ClientSession) -> None:
    gui.add_markdown(_HELP)
    mode = gui.add_button_group("Click mode", CLICK_MODES)
    shown = gui.add_markdown(_mode_text(s.tool.mode))

    def on_mode(ev: Any) -> None:
        s.tool.set_mode(ev.target.value)
        s.console.show_draft(s)
        s.notify("Click mode", f"clicks now set: {ev.target.value}", "info", 2)

    def show_mode(_: Any) -> None:  # also follows a mode set by the panels (a loaded path)
        text = _mode_text(s.tool.mode)
        if shown.content != text:
            shown.content = text

    mode.on_click(on_mode)
    s.refreshers.append(show_mode)
    s.register(mode)


def _waypoints(gui: viser.GuiApi, s: ClientSession) -> None:
    send = gui.add_button("Send waypoints", color="orange")
    clear = gui.add_button("Clear waypoint draft", color="gray")

    def on_send(_: Any) -> None:
        out = s.tool.send_waypoints()
        if out.command is None:
            s.notify("Waypoints", out.notice or "", "warning")
            return

        def accepted() -> None:
            s.tool.waypoints.clear()
            s.console.show_draft(s)

        s.submit(out.command, ok="=", on_ok=accepted)

    def on_clear(_: Any) -> None:
        s.tool.waypoints.clear()
        s.console.show_draft(s)

    send.on_click(on_send)
    clear.on_click(on_clear)
    clear_nogo = gui.add_button("Clear no-go regions", color="gray")
    clear_nogo.on_click(lambda _: s.submit(c.SetNoGo(rects=(), source=s.source), ok="="))
    s.register(send, clear, clear_nogo)


def _picks(gui: viser.GuiApi, s: ClientSession) -> None:
    track = gui.add_button("Track picked points", color="teal")
    clear = gui.add_button("Clear picked points", color="gray")

    def on_track(_: Any) -> None:
        out = s.tool.send_picks()
        if out.command is None:
            s.notify("Feature points", out.notice or "", "warning")
            return

        def accepted() -> None:
            s.console.live.seed_points(tuple(s.tool.picks))
            s.tool.picks.clear()
            s.console.show_draft(s)

        s.submit(out.command, ok="=", on_ok=accepted)

    def on_clear(_: Any) -> None:
        s.tool.picks.clear()
        s.console.show_draft(s)

    track.on_click(on_track)
    clear.on_click(on_clear)
    s.register(track, clear)


def build_goal_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the goal controls to ``gui``."""
    if s.console.engine.snapshot(events=0).point_dim != 2:
        build_sensor_section(gui, s)
        build_path_section(gui, s)
        return
    _click_modes(gui, s)
    _waypoints(gui, s)
    if s.console.engine.snapshot(events=0).pickable:
        _picks(gui, s)
    build_shape_section(gui, s)
    build_path_section(gui, s)
