"""The *Session* tab: robot, scene and seed (``ChooseSession``, refused while running)."""

from __future__ import annotations

from typing import Any

import viser

from app.backend.engine import commands as c
from app.backend.session import scenes as session_scenes
from app.interfaces.robots import ROBOTS, check_robot
from app.ui.client import ClientSession


def builtin_scenes(current: str) -> tuple[str, ...]:
    """The simulator's built-in scene names (plus ``current`` if it is not one of them)."""
    names = list(session_scenes.builtin_scenes())
    if current not in names:
        names.append(current)
    return tuple(names)


def session_command(
    robot: str, scene: str, path: str, seed: Any, source: str, tracker: str | None = None
) -> c.ChooseSession:
    """``ChooseSession`` from the tab's values (a non-empty path wins over the dropdown).

    Raises:
        ValueError: for an unknown robot or a seed that is not a non-negative integer.
    """
    check_robot(robot)
    try:
        seed_i = int(seed)
    except (TypeError, ValueError):
        raise ValueError(f"the seed must be an integer, got {seed!r}") from None
    if seed_i != seed or not 0 <= seed_i < 2**31:
        raise ValueError(f"the seed must be an integer in [0, 2^31), got {seed!r}")
    chosen = path.strip() or scene
    if len(chosen) > 512:
        raise ValueError("the scene path is longer than 512 characters")
    if tracker not in (None, "markers", "lk"):
        raise ValueError(f"the tracker must be markers or lk, got {tracker!r}")
    return c.ChooseSession(
        robot=robot,
        scene=chosen,
        seed=seed_i,
        tracker=tracker,  # type: ignore[arg-type]
        source=source,
    )


def _robot_step_bounds(s: ClientSession) -> None:
    """After a session change, send the new robot's per-step bounds Δθmax.

    ``ChooseSession`` keeps the controller configuration, whose step bounds are in the
    previous robot's joint units (rad vs. m of tendon): on cm3 the endowrist's 0.01 would
    be a 10 mm tendon step, a tracking-error FAULT at once.
    """
    from app.backend.session.presets import step_max_for

    snap = s.console.engine.snapshot(events=0)
    bounds = step_max_for(snap.robot, len(snap.joint_names))
    if tuple(snap.controller_config.step_max or ()) != bounds:
        s.submit(
            c.SetParams(step_max=bounds, source=s.source),
            ok=f"step bounds for {snap.robot}: {', '.join(f'{x:g}' for x in bounds)}",
        )


def build_session_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the session chooser to ``gui``."""
    snap = s.console.engine.snapshot(events=0)
    robot = gui.add_dropdown(
        "Robot", ROBOTS, initial_value=snap.robot if snap.robot in ROBOTS else ROBOTS[0]
    )
    scenes = builtin_scenes(snap.scene)
    scene = gui.add_dropdown("Scene", scenes, initial_value=snap.scene)
    path = gui.add_text("…or scene file", "", hint="Path to a scene .toml (overrides the list)")
    seed = gui.add_number("Seed", snap.seed, min=0, step=1)
    trackers = ("markers", "lk")
    tracker = gui.add_dropdown(
        "Tracker",
        trackers,
        initial_value=snap.tracker if snap.tracker in trackers else "markers",
        hint="markers: the colour bands; lk: Lucas-Kanade on points picked on the image",
    )
    load = gui.add_button("Load session", color="blue", hint="Rebuild the session (stop it first)")

    def on_load(_: Any) -> None:
        try:
            now = s.console.engine.snapshot(events=0).tracker
            chosen = tracker.value if now in trackers else None  # not: ground truth, 3-D sensors
            cmd = session_command(
                robot.value, scene.value, path.value, seed.value, s.source, chosen
            )
        except ValueError as exc:
            s.notify("Session refused", str(exc), "error", 8)
            return
        s.notify("Loading session", f"{cmd.robot} in {cmd.scene}, seed {cmd.seed} …", "info", 3)
        s.submit(cmd, ok="=", on_ok=lambda: _robot_step_bounds(s))

    load.on_click(on_load)
    s.register(robot, scene, path, seed, tracker, load)
