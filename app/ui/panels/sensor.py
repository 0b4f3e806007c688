"""The tip's goal in a 3-D sensor session (``ddpmi console --feedback em|fbg``): x, y, z in mm.

The sensor reports in its own frame, unknown to the controller as the camera's pose is; the
goal is given in that frame (*Use the current tip* fills in the newest reading). Image
clicks set nothing in such a session (the console refuses them with a notice).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser

from app.backend.engine import commands as c
from app.backend.engine.snapshot import EngineSnapshot
from app.backend.goals.goal import SENSOR_EPS_MM, SENSOR_RANGE_MM
from app.ui.client import ClientSession


def sensor_command(x: Any, y: Any, z: Any, eps: Any, source: str) -> c.SetSensorTarget:
    """``SetSensorTarget`` from the form's fields, mm.

    Raises:
        ValueError: a field that is not a finite number, a point beyond the sensor's range, or
            ε not > 0.
    """
    try:
        p = [float(a) for a in (x, y, z)]
        e = float(eps)
    except (TypeError, ValueError):
        raise ValueError(
            f"x, y, z and ε must be numbers, got {x!r}, {y!r}, {z!r}, {eps!r}"
        ) from None
    if not all(math.isfinite(a) for a in p):
        raise ValueError(f"x, y, z must be finite, got {p}")
    if math.hypot(*p) > SENSOR_RANGE_MM:
        raise ValueError(f"the point is beyond the sensor's {SENSOR_RANGE_MM:g} mm range")
    if not (math.isfinite(e) and e > 0):
        raise ValueError(f"ε must be > 0 mm, got {eps!r}")
    return c.SetSensorTarget(x=p[0], y=p[1], z=p[2], eps=e, source=source)


def current_tip(snap: EngineSnapshot) -> tuple[float, float, float] | None:
    """The newest sensor reading of the tip, mm (None: none yet or lost)."""
    sample = snap.sample
    tip = snap.roles.get("tip", ())
    if sample is None or not len(tip):
        return None
    p = np.asarray(sample.points, dtype=float)[int(tip[0])]
    return tuple(float(a) for a in p) if p.shape == (3,) and np.isfinite(p).all() else None  # type: ignore[return-value]


def build_sensor_section(gui: viser.GuiApi, s: ClientSession) -> None:
    """The sensor-goal form, in the current container."""
    engine = s.console.engine
    kind = engine.snapshot(events=0).feedback
    gui.add_markdown(
        f"**3-D feedback ({kind}, mm)**: image clicks set nothing; give the tip's"
        " goal in the sensor's own frame."
    )
    start = current_tip(engine.snapshot(events=0)) or (0.0, 0.0, 0.0)
    with gui.add_form("Sensor target (mm)") as form:
        x = gui.add_number("x (mm)", round(start[0], 2), step=0.01)
        y = gui.add_number("y (mm)", round(start[1], 2), step=0.01)
        z = gui.add_number("z (mm)", round(start[2], 2), step=0.01)
        eps = gui.add_number("ε (mm)", SENSOR_EPS_MM, min=0.0, step=0.01)
        apply = gui.add_button("Apply sensor target", color="blue")
    here = gui.add_button(
        "Use the current tip", color="gray", hint="Fill x, y, z with the newest reading"
    )
    apply.on_click(lambda _: form.submit())

    @form.on_submit
    def _(_: Any) -> None:
        try:
            cmd = sensor_command(x.value, y.value, z.value, eps.value, s.source)
        except ValueError as exc:
            s.notify("Sensor target refused", str(exc), "error", 8)
            return
        s.submit(cmd, ok="=")

    def on_here(_: Any) -> None:
        p = current_tip(engine.snapshot(events=0))
        if p is None:
            s.notify("No reading", "the sensor has no tip reading yet", "warning", 4)
            return
        x.value, y.value, z.value = (round(a, 2) for a in p)

    here.on_click(on_here)
    s.register(x, y, z, eps, apply, here)
