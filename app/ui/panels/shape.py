"""Shape goals in the *Goal* tab: C (one curvature), S (two signed radii), mixed (tip + bend).

Each is a form committed with its *Apply* button: typing sends nothing. The mixed goal's tip
is the pixel clicked in the ``mixed`` click mode (or typed ``u, v``); its curvature weight
``w`` (px of tip error per 1/kpx of curvature error) is a slider, 0.5-8.
"""

from __future__ import annotations

import math
from typing import Any

import viser

from app.backend.engine import commands as c
from app.backend.goals.goal import MIXED_CURVATURE_WEIGHT, RADIUS_RANGE_PX
from app.ui.client import ClientSession

CURVATURE_UNITS = ("radius (px)", "κ (1/px)")
#: The mixed goal's curvature weight slider, px per 1/kpx.
WEIGHT_RANGE = (0.5, 8.0)
_STRAIGHT = {
    "inf": math.inf,
    "+inf": math.inf,
    "-inf": -math.inf,
    "∞": math.inf,
    "straight": math.inf,
}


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


def parse_signed_radius(text: Any, what: str) -> float:
    """A signed segment radius, px: a number with |R| >= 5, or ``inf`` / ``straight``.

    Raises:
        ValueError: naming ``what``.
    """
    word = str(text).strip().lower()
    if word in _STRAIGHT:
        return _STRAIGHT[word]
    try:
        r = float(word)
    except ValueError:
        raise ValueError(
            f"{what} must be a number of px or 'inf' (straight), got {text!r}"
        ) from None
    lo = RADIUS_RANGE_PX[0]
    if math.isnan(r) or abs(r) < lo:
        raise ValueError(f"{what} must have |R| >= {lo:g} px (or be 'inf'), got {text!r}")
    return r


def s_shape_command(r1: Any, r2: Any, source: str) -> c.SetShape:
    """``SetShape`` from the two signed radii fields (base segment first).

    Raises:
        ValueError: for a field that is not a valid signed radius.
    """
    radii = (parse_signed_radius(r1, "R1"), parse_signed_radius(r2, "R2"))
    return c.SetShape(radii=radii, source=source)


def parse_tip(text: Any, resolution: tuple[int, int]) -> tuple[float, float]:
    """``"u, v"`` -> a pixel inside the ``(W, H)`` image.

    Raises:
        ValueError: not two numbers, or outside the image.
    """
    parts = [p for p in str(text).replace(";", ",").split(",") if p.strip()]
    try:
        u, v = (float(p) for p in parts)
    except ValueError:
        raise ValueError(
            "click the tip target on the image first (click mode 'mixed'), or type 'u, v' px"
        ) from None
    w, h = resolution
    if not (0 <= u < w and 0 <= v < h):
        raise ValueError(f"the tip ({u:g}, {v:g}) px is outside the {w}x{h} image")
    return u, v


def mixed_command(
    tip: Any, radius: Any, weight: Any, resolution: tuple[int, int], source: str
) -> c.SetMixed:
    """``SetMixed`` from the tip text, the radius px and the weight (px per 1/kpx).

    Raises:
        ValueError: with an operator-readable message for any bad field.
    """
    u, v = parse_tip(tip, resolution)
    lo, hi = RADIUS_RANGE_PX
    try:
        r, w = float(radius), float(weight)
    except (TypeError, ValueError):
        raise ValueError(f"radius and weight must be numbers, got {radius!r}, {weight!r}") from None
    if not (math.isfinite(r) and lo <= r <= hi):
        raise ValueError(f"the radius must be in [{lo:g}, {hi:g}] px, got {radius!r}")
    if not (math.isfinite(w) and WEIGHT_RANGE[0] <= w <= WEIGHT_RANGE[1]):
        raise ValueError(
            f"the weight must be in [{WEIGHT_RANGE[0]:g}, {WEIGHT_RANGE[1]:g}], got {weight!r}"
        )
    return c.SetMixed(u=u, v=v, radius_px=r, curvature_weight=w, source=source)


def _apply(s: ClientSession, title: str, make: Any) -> None:
    """Build a command (``make()``) and submit it, or tell the operator why not."""
    try:
        cmd = make()
    except ValueError as exc:
        s.notify(f"{title} refused", str(exc), "error", 8)
        return
    s.submit(cmd, ok="=")


def _curvature_form(gui: viser.GuiApi, s: ClientSession) -> None:
    with gui.add_form("C-shape: curvature goal") as form:
        unit = gui.add_dropdown("Unit", CURVATURE_UNITS, initial_value=CURVATURE_UNITS[0])
        value = gui.add_number("Value", 300.0, step=0.0001, hint="Radius px (paper: 300) or κ 1/px")
        apply = gui.add_button("Apply curvature", color="blue")
    apply.on_click(lambda _: form.submit())
    form.on_submit(
        lambda _: _apply(
            s, "Curvature goal", lambda: curvature_command(unit.value, value.value, s.source)
        )
    )
    s.register(unit, value, apply)


def _s_shape_form(gui: viser.GuiApi, s: ClientSession) -> None:
    if "s_shape" not in s.console.engine.snapshot(events=0).roles:
        gui.add_markdown("*S-shape*: this robot has no five body points (the cm3 has).")
        return
    with gui.add_form("S-shape: two segment radii") as form:
        r1 = gui.add_text(
            "R1 (px)", "300", hint="Base segment; signed (+: clockwise on screen); inf: straight"
        )
        r2 = gui.add_text("R2 (px)", "-300", hint="Tip segment; opposite sign to R1 makes an S")
        apply = gui.add_button("Apply S-shape", color="blue")
    apply.on_click(lambda _: form.submit())
    form.on_submit(
        lambda _: _apply(s, "S-shape goal", lambda: s_shape_command(r1.value, r2.value, s.source))
    )
    s.register(r1, r2, apply)


def _mixed_form(gui: viser.GuiApi, s: ClientSession) -> None:
    res = s.console.engine.snapshot(events=0).resolution
    with gui.add_form("Mixed: tip here, with this bend") as form:
        tip = gui.add_text("Tip (u, v) px", "", hint="Click the image in the 'mixed' click mode")
        radius = gui.add_number(
            "Radius (px)", 300.0, min=RADIUS_RANGE_PX[0], max=RADIUS_RANGE_PX[1], step=1.0
        )
        weight = gui.add_slider(
            "Curvature weight w",
            min=WEIGHT_RANGE[0],
            max=WEIGHT_RANGE[1],
            step=0.1,
            initial_value=MIXED_CURVATURE_WEIGHT,
            hint="px of tip error per 1/kpx of curvature error",
        )
        apply = gui.add_button("Apply mixed goal", color="blue")
    apply.on_click(lambda _: form.submit())
    form.on_submit(
        lambda _: _apply(
            s,
            "Mixed goal",
            lambda: mixed_command(tip.value, radius.value, weight.value, res, s.source),
        )
    )
    s.register(tip, radius, weight, apply)

    def show_tip() -> None:
        if s.tool.mode == "mixed" and s.tool.mixed_tip is not None:
            tip.value = "{:.2f}, {:.2f}".format(*s.tool.mixed_tip)

    s.after_click.append(show_tip)


def build_shape_section(gui: viser.GuiApi, s: ClientSession) -> None:
    """The three shape-goal forms, in a folder of the current container."""
    with gui.add_folder("Shape goal"):
        _curvature_form(gui, s)
        _s_shape_form(gui, s)
        _mixed_form(gui, s)
