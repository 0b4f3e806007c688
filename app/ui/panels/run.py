"""The *Run* tab: enable/home, start, pause, resume, stop, mode switch and teleop jog.

Teleop jogs are given as a multiple of the joint's per-step bound Δθmax, so one setting
is safe on every robot (rad for angles, m for tendons); the engine spreads a jog over
several steps (at most Δθmax each) and clips to the joint limits.
"""

from __future__ import annotations

import math
from typing import Any

import viser

from app.backend.engine import commands as c
from app.ui.client import ClientSession

#: Allowed jog size, in multiples of Δθmax.
JOG_RANGE = (0.1, 50.0)


def jog_delta(multiple: Any, step_max: float, sign: int) -> float:
    """The jog increment ``sign * multiple * step_max`` (joint units).

    Raises:
        ValueError: when ``multiple`` is not a finite number in :data:`JOG_RANGE`.
    """
    try:
        k = float(multiple)
    except (TypeError, ValueError):
        raise ValueError(f"the jog size must be a number, got {multiple!r}") from None
    lo, hi = JOG_RANGE
    if not (math.isfinite(k) and lo <= k <= hi):
        raise ValueError(f"the jog size must be in [{lo:g}, {hi:g}] x Δθmax, got {multiple!r}")
    return sign * k * step_max


def build_run_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the run controls to ``gui`` (inside the current container)."""
    src = s.source
    enable = gui.add_button(
        "Enable + home", icon=viser.Icon.POWER, hint="Enable the arm and home it"
    )
    disable = gui.add_button("Disable", color="gray")
    enable.on_click(lambda _: s.submit(c.Enable(home=True, source=src), ok="="))
    disable.on_click(lambda _: s.submit(c.Disable(source=src), ok="="))
    start = gui.add_button("Start", color="green", icon=viser.Icon.PLAYER_PLAY)
    pause = gui.add_button("Pause", color="yellow", icon=viser.Icon.PLAYER_PAUSE)
    resume = gui.add_button("Resume", color="teal")
    stop = gui.add_button("Stop", color="orange", icon=viser.Icon.PLAYER_STOP)
    start.on_click(lambda _: s.submit(c.Start(source=src)))
    pause.on_click(lambda _: s.submit(c.Pause(source=src)))
    resume.on_click(lambda _: s.submit(c.Resume(source=src)))
    stop.on_click(lambda _: s.submit(c.Stop(source=src)))
    mode = gui.add_button_group(
        "Mode", ("autonomy", "teleop"), hint="Hand over between autonomy and teleop"
    )
    mode.on_click(lambda ev: s.submit(c.SetMode(mode=ev.target.value, source=src), ok="="))
    s.register(enable, disable, start, pause, resume, stop, mode)
    _build_jog(gui, s)


def _build_jog(gui: viser.GuiApi, s: ClientSession) -> None:
    snap = s.console.engine.snapshot(events=0)
    names = snap.joint_names
    step_max = snap.controller_config.step_max or (0.01,) * len(names)
    with gui.add_folder("Teleop jog", expand_by_default=False):
        size = gui.add_number(
            "Jog × Δθmax",
            5.0,
            min=JOG_RANGE[0],
            max=JOG_RANGE[1],
            step=0.1,
            hint="Increment per click, in multiples of the per-step bound",
        )
        s.register(size)
        for i, name in enumerate(names):
            group = gui.add_button_group(name, ("−", "+"), hint=f"Δθmax = {step_max[i]:g} per step")

            def on_jog(ev: Any, i: int = i) -> None:
                now = s.console.engine.snapshot(events=0).controller_config.step_max
                bound = (now or step_max)[i]
                try:
                    delta = jog_delta(size.value, bound, -1 if ev.target.value == "−" else 1)
                except ValueError as exc:
                    s.notify("Jog refused", str(exc), "error")
                    return
                s.submit(c.Jog(joint=i, delta=delta, source=s.source))

            group.on_click(on_jog)
            s.register(group)
