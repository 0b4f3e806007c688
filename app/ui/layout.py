"""One browser's GUI: control panel (right) and status panel (left), and its camera views.

Rebuilt from scratch for every browser that connects and after every ``ChooseSession``
(joint names and resolution may change). The E-STOP is the first control, red, always
enabled (also on the Escape key, registered once for all browsers by the console).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from app.backend.engine import commands as c
from app.ui.client import ClientSession
from app.ui.panels.goal import build_goal_tab
from app.ui.panels.params import build_params_tab
from app.ui.panels.recordings import build_recordings_tab
from app.ui.panels.run import build_run_tab
from app.ui.panels.session import build_session_tab
from app.ui.panels.status import StatusPanel

VIEWS = ("camera", "3D", "both")
#: Vertical field of view of the browser camera in every preset view, rad.
VIEW_FOV = 0.8


def view_pose(console: Any, view: str, aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(position, look_at, up)`` of a preset view."""
    plane = console.live.plane
    if view == "camera" or console.scene3d.size == 0.0:
        p = plane.viewer_pose(VIEW_FOV, aspect)
        return p.position, p.look_at, p.up
    if view == "3D":
        centre, size = console.scene3d.centre, console.scene3d.size
        return centre + size * np.array([0.4, -0.85, 0.5]), centre, np.array([0.0, 0.0, 1.0])
    # both: look at the middle of image and robot group, far enough for both.
    left = np.asarray(plane.position, float) - np.array([plane.render_width / 2, 0, 0])
    right = console.scene3d.centre + np.array([console.scene3d.size / 2, 0, 0])
    mid = (left + right) / 2
    half_w = (right[0] - left[0]) / 2 * 1.08
    dist = half_w / (np.tan(VIEW_FOV / 2) * max(aspect, 1e-3))
    return mid - np.array([0.0, dist, 0.0]), mid, np.array([0.0, 0.0, 1.0])


def set_view(s: ClientSession, view: str) -> None:
    """Point this browser's camera at a preset view (fov, then position before look_at)."""
    cam = s.client.camera
    aspect = cam.aspect if np.isfinite(cam.aspect) and cam.aspect > 0 else 16 / 9
    pos, look, up = view_pose(s.console, view, aspect)
    with s.client.atomic():
        cam.fov = VIEW_FOV
        cam.position = tuple(pos)
        cam.look_at = tuple(look)
        cam.up_direction = tuple(up)
    s.view = view
    s.view_pose = (pos, look, up)
    s.view_aspect = aspect


def watch_canvas(s: ClientSession) -> None:
    """Refit the preset view when the browser's canvas changes shape (resize, docking)."""

    def on_camera(cam: viser.CameraHandle) -> None:
        try:
            aspect = cam.aspect
        except AssertionError:  # no camera message yet
            return
        if s.view and abs(aspect - s.view_aspect) > 1e-3 * max(aspect, 1e-6):
            set_view(s, s.view)

    s.client.camera.on_update(on_camera)


def _control_header(gui: viser.GuiApi, s: ClientSession) -> None:
    estop = gui.add_button(
        "E-STOP",
        color="red",
        icon=viser.Icon.HAND_STOP,
        hint="Emergency stop: hold at once (also the Escape key)",
    )
    estop.on_click(lambda ev: s.console.estop(ev.client_id))
    take = gui.add_button("Take control", color="violet", hint="Explicit hand-over to this browser")
    release = gui.add_button("Release control", color="gray")
    take.on_click(lambda _: s.submit(c.AcquireControl(force=True, source=s.source), ok="="))
    release.on_click(lambda _: s.submit(c.ReleaseControl(source=s.source), ok="="))
    s.register(release)
    view = gui.add_button_group("View", VIEWS, hint="camera image / 3-D robot / both")
    view.on_click(lambda ev: set_view(s, ev.target.value))


def build_client_gui(s: ClientSession) -> None:
    """(Re)build the whole GUI of one browser."""
    gui = s.client.gui
    gui.reset()
    s.controls.clear()
    s.refreshers.clear()
    s.after_click.clear()
    s.operator = None
    status_panel = gui.add_panel()
    with status_panel.add_tab("Status", viser.Icon.ACTIVITY):
        s.panel = StatusPanel(gui, s.console.rerun_url, s.console.rerun_note)
    status_panel.dock_left()
    status_panel.set_width(300)
    _control_header(gui, s)
    tabs = gui.add_tab_group()
    for label, build in (
        ("Run", build_run_tab),
        ("Goal", build_goal_tab),
        ("Params", build_params_tab),
        ("Session", build_session_tab),
        ("Replay", build_recordings_tab),
    ):
        with tabs.add_tab(label):
            build(gui, s)
    s.set_operator(s.console.engine.snapshot(events=0).holder in (None, s.source))
