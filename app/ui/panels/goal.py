"""The *Goal* tab: click mode (target / waypoints / no-go) and the curvature goal form.

The curvature goal is committed with *Apply* (a form): typing a number sends nothing.
"""

from __future__ import annotations

import math
from typing import Any

import viser

from app.backend import commands as c
from app.backend.goals import RADIUS_RANGE_PX
from app.ui.clicks import CLICK_MODES
from app.ui.client import ClientSession

CURVATURE_UNITS = ("radius (px)", "κ (1/px)")


def curvature_command(unit: str, value: Any, source: str) -> c.SetCurvature:
    """``SetCurvature`` from the form's unit and value.

    Raises:
        ValueError: with an operator-readable message for a non-numeric or out-of-range value.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"the curvature goal must be a number, got {value!r}") from None
    lo, hi = RADIUS_RANGE_PX
    if unit == CURVATURE_UNITS[0]:
        if not (math.isfinite(x) and lo <= x <= hi):
            raise ValueError(f"the radius must be in [{lo:g}, {hi:g}] px, got {value!r}")
        return c.SetCurvature(radius_px=x, source=source)
    if unit == CURVATURE_UNITS[1]:
        if not (math.isfinite(x) and 1 / hi <= x <= 1 / lo):
            raise ValueError(f"κ must be in [{1 / hi:g}, {1 / lo:g}] 1/px, got {value!r}")
        return c.SetCurvature(kappa=x, source=source)
    raise ValueError(f"unknown unit {unit!r}; one of {CURVATURE_UNITS}")


def build_goal_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the goal controls to ``gui``."""
    src, live = s.source, s.console.live
    gui.add_markdown("Click the camera image: **target** sets the tip's goal; **waypoints** "
                     "collects targets visited in order; **no-go** takes two opposite corners.")  # fmt: skip
    mode = gui.add_button_group("Click mode", CLICK_MODES)

    def on_mode(ev: Any) -> None:
        s.tool.set_mode(ev.target.value)
        live.set_draft(s.tool.draft())
        s.notify("Click mode", f"clicks now set: {ev.target.value}", "info", 2)

    mode.on_click(on_mode)
    send = gui.add_button("Send waypoints", color="orange")
    clear = gui.add_button("Clear waypoint draft", color="gray")

    def on_send(_: Any) -> None:
        out = s.tool.send_waypoints()
        if out.command is None:
            s.notify("Waypoints", out.notice or "", "warning")
            return

        def accepted() -> None:
            s.tool.waypoints.clear()
            live.set_draft(s.tool.draft())

        s.submit(out.command, ok="=", on_ok=accepted)

    def on_clear(_: Any) -> None:
        s.tool.waypoints.clear()
        live.set_draft(s.tool.draft())

    send.on_click(on_send)
    clear.on_click(on_clear)
    clear_nogo = gui.add_button("Clear no-go regions", color="gray")
    clear_nogo.on_click(lambda _: s.submit(c.SetNoGo(rects=(), source=src), ok="="))
    s.register(mode, send, clear, clear_nogo)

    with gui.add_form("Curvature goal") as form:
        unit = gui.add_dropdown("Unit", CURVATURE_UNITS, initial_value=CURVATURE_UNITS[0])
        value = gui.add_number("Value", 300.0, step=0.0001, hint="Radius px (paper: 300) or κ 1/px")
        apply = gui.add_button("Apply curvature", color="blue")
    apply.on_click(lambda _: form.submit())

    @form.on_submit
    def _(_: Any) -> None:
        try:
            cmd = curvature_command(unit.value, value.value, src)
        except ValueError as exc:
            s.notify("Curvature goal refused", str(exc), "error", 8)
            return
        s.submit(cmd, ok="=")

    s.register(unit, value, apply)
