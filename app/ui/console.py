"""The viser console: server, per-browser sessions, clicks on the image, the refresh thread.

Thread model (docs/design/console.md): viser runs sync callbacks on its thread pool;
they only validate and submit commands to the engine. One GUI thread
(:mod:`app.ui.refresh`) pushes every new camera frame once, as the camera loop publishes
it, and every ``1/status_hz`` s (~10 Hz) refreshes the status, plots, event log, roles and
the 3-D view; it reads the engine's published state only.
"""

from __future__ import annotations

import logging
import pathlib
import threading
import time
from typing import Any

import rich
import viser

from app.backend.access import AccessPolicy
from app.backend.api.netsafety import warn_if_public
from app.backend.engine import SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.snapshot import EngineSnapshot
from app.backend.engine.telemetry import EngineState
from app.ui.client import ClientSession
from app.ui.config import GuiConfig
from app.ui.layout import VIEWS, build_client_gui, set_view, watch_canvas
from app.ui.live_image import LiveImage
from app.ui.notices import EventWatcher
from app.ui.phase_lane import PhaseLane
from app.ui.pixel import ray_to_pixel
from app.ui.refresh import RefreshThread
from app.ui.rolling import RollingSeries
from app.ui.scene3d import Scene3D
from app.ui.status_view import read_status
from app.ui.viser_access import guarded_viser

log = logging.getLogger(__name__)


def refuse_share_url(*_args: Any, **_kwargs: Any) -> None:
    """Replacement of ``ViserServer.request_share_url``: no public tunnel, ever."""
    log.warning("a browser asked for a public share link: refused (the console is local only)")


class Console:
    """The browser console over one :class:`~app.backend.engine.SessionEngine`."""

    def __init__(
        self,
        engine: SessionEngine,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        gui: GuiConfig | None = None,
        recordings_dir: str | pathlib.Path = "recordings",
        rerun_url: str | None = None,
        rerun_note: str = "not running",
        access: AccessPolicy | None = None,
    ) -> None:
        """Start the viser server (bound before this returns) and the refresh thread.

        Args:
            engine: the session engine (its loop runs elsewhere).
            host: bind address (127.0.0.1 unless the operator says otherwise).
            port: GUI port; viser moves to the next free one when taken (see :attr:`port`).
            gui: refresh rates and looks.
            recordings_dir: the folder the *Recordings* tab lists.
            rerun_url: URL of the live Rerun viewer, shown as a link (None: ``rerun_note``).
            rerun_note: why there is no Rerun viewer.
            access: token, Origin and Host checks on the page and its websocket (None: none).
        """
        logging.getLogger("websockets").setLevel(logging.CRITICAL)
        warn_if_public("GUI", host)
        self.engine = engine
        self.gui = gui or GuiConfig()
        self.recordings_dir = pathlib.Path(recordings_dir)
        self.rerun_url, self.rerun_note = rerun_url, rerun_note
        # viser 1.1.1 prints its banner and "Server stopped" with rich.print whatever
        # ``verbose`` says: rich's global console goes to stderr, stdout stays for --json.
        rich.reconfigure(stderr=True)
        self.access = access
        with guarded_viser(access):
            self.server = viser.ViserServer(
                host=host, port=port, label="DD-PMI console", verbose=False
            )
        if access is not None:
            access.add_port(self.server.get_port())
        # A share request from any browser would open a public tunnel: refuse it (the
        # handler looks the method up on the instance at call time).
        self.server.request_share_url = refuse_share_url  # type: ignore[method-assign]
        self.server.gui.configure_theme(
            show_logo=False, show_share_button=False, control_width="medium"
        )
        self.server.gui.main_panel.dock_right()
        self.sessions: dict[int, ClientSession] = {}
        self._sessions_lock = threading.Lock()
        self.series = RollingSeries(self.gui.plot_points)
        self.lane = PhaseLane()
        self.events = EventWatcher(self)
        snap = engine.snapshot(events=0)
        self.live = LiveImage(
            self.server,
            snap.resolution,
            scale=self.gui.image_scale,
            jpeg_quality=self.gui.jpeg_quality,
            trace_points=self.gui.trace_points,
        )
        self.scene3d = Scene3D(self.server)
        self._session_id = snap.session_id
        self.scene3d.build(snap.world, self.live.plane)
        self._set_initial_camera()
        self.server.scene.on_click()(self._on_click)
        estop = self.server.gui.add_command(
            "E-STOP",
            description="Emergency stop (Escape)",
            hotkey="escape",
            icon=viser.Icon.HAND_STOP,
        )
        estop.on_trigger(lambda ev: self.estop(ev.client_id))
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.refresher = RefreshThread(self)
        self.refresher.start()

    # ------------------------------------------------------------------ server facts
    @property
    def port(self) -> int:
        """The port actually bound (viser skips to the next free one when asked for a busy one)."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """``http://host:port``."""
        return f"http://{self.server.get_host()}:{self.port}"

    @property
    def operator_url(self) -> str:
        """What the operator opens: :attr:`url` with the token (``/?token=…``)."""
        return self.url + "/" if self.access is None else self.access.url(self.url)

    def _set_initial_camera(self) -> None:
        pose = self.live.plane.viewer_pose(1.0, 16 / 9)
        cam = self.server.initial_camera
        cam.fov = 1.0
        cam.position = tuple(pose.position)
        cam.look_at = tuple(pose.look_at)
        cam.up = tuple(pose.up)

    # ------------------------------------------------------------------ clients
    def session(self, client_id: int | None) -> ClientSession | None:
        """The session of a connected browser."""
        with self._sessions_lock:
            return None if client_id is None else self.sessions.get(client_id)

    def all_sessions(self) -> list[ClientSession]:
        """Every connected browser's session."""
        with self._sessions_lock:
            return list(self.sessions.values())

    def _on_connect(self, client: viser.ClientHandle) -> None:
        s = ClientSession(self, client)
        with self._sessions_lock:
            self.sessions[client.client_id] = s
        if self.engine.snapshot(events=0).holder is None:
            # The first browser controls; the engine's queue orders competing requests.
            self.engine.submit(c.AcquireControl(source=s.source))
        build_client_gui(s)
        set_view(s, VIEWS[0])
        watch_canvas(s)
        log.info("browser %s connected", s.source)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._sessions_lock:
            s = self.sessions.pop(client.client_id, None)
        if s is None:
            return
        snap = self.engine.snapshot(events=0)
        if snap.holder == s.source:
            # Deadman: the operator is gone, so autonomous motion pauses before control is freed.
            if snap.state in (EngineState.RUNNING, EngineState.CONVERGED):
                self.engine.submit(c.Pause(source=s.source))
            self.engine.submit(c.ReleaseControl(source=s.source))
            self.engine.submit(c.SourceGone(source=s.source))
            for other in self.all_sessions():
                other.notify(
                    "Control is free", f"{s.source} left; take control to command.", "warning", 8
                )
        self.live.set_draft(())
        log.info("browser %s disconnected", s.source)

    # ------------------------------------------------------------------ commands from the scene
    def estop(self, client_id: int | None) -> None:
        """E-STOP from a browser (button or Escape): accepted from anyone, at once."""
        source = "gui:unknown" if client_id is None else f"gui:{client_id}"
        self.engine.submit(c.EStop(source=source))
        s = self.session(client_id)
        if s is not None:
            s.notify("E-STOP", "Holding position. Enable to continue.", "error", 6)

    def _on_click(self, ev: Any) -> None:
        s = self.session(ev.client_id)
        if s is None:
            return
        hit = ray_to_pixel(ev.ray_origin, ev.ray_direction, self.live.plane)
        if hit is None:
            return  # the ray missed the image plane altogether (e.g. a click in the 3-D view)
        if s.replay is not None:
            s.notify(
                "Replay",
                "Clicks do not command the robot during a replay: Back to live first.",
                "warning",
                4,
            )
            return
        snap = self.engine.snapshot(events=0)
        holder = snap.holder
        if holder not in (None, s.source):
            s.notify(
                "Read-only", f"{holder} has control: take control to set targets.", "warning", 4
            )
            return
        if snap.point_dim != 2:
            s.notify(
                "3-D sensor session",
                "Image clicks set nothing here: the feedback is in mm."
                " Enter the tip's goal in the Goal tab (x, y, z).",
                "warning",
                6,
            )
            return
        if s.tool.mode == "target" and hit.inside:
            warning = self.live.reach.check(s.source, hit.u, hit.v, time.monotonic())
            if warning is not None:  # held: nothing moves until the same click comes again
                s.notify("Far outside the reached region", warning, "warning", 8)
                return
        s.rapid_click()
        out = s.tool.click(hit, snap.nogo)
        self.show_draft(s)
        for hook in s.after_click:
            hook()
        if out.notice:
            s.notify("Click", out.notice, "info" if hit.inside else "warning", 4)
        if out.command is not None:
            s.submit(out.command)

    def show_draft(self, s: ClientSession) -> None:
        """Draw this browser's pending clicks over the live image."""
        self.live.set_draft(s.tool.draft(), path=s.tool.mode == "path")

    # ------------------------------------------------------------------ refresh (GUI thread)
    def _snapshot(self, events: int = 0) -> EngineSnapshot:
        """The engine's state; rebuilds what depends on the session when it was swapped."""
        snap = self.engine.snapshot(events)
        if snap.session_id != self._session_id:
            self._on_new_session(snap)
        return snap

    def push_frame(self, now: float) -> None:
        """A new camera sample: draw and push it (GUI thread)."""
        self.live.refresh(self._snapshot(), now)

    def replay_tick(self, dt: float) -> None:
        """Advance the replays of the browsers that replay (GUI thread)."""
        for s in self.all_sessions():
            if s.replay is not None:
                s.replay.tick(dt)

    def status_tick(self, now: float) -> None:
        """Status, plots, events, roles, 3-D view; the overlay of a still camera (GUI thread)."""
        snap = self._snapshot(self.gui.events_shown)
        self.live.refresh(snap, now)
        sessions = self.all_sessions()
        view = read_status(snap)
        if snap.latest is not None:
            self.series.add(view.step, view.t_s, view.ede, view.ymm)
            self.lane.add(view.step, view.phase)
        view = view._replace(lane=self.lane.segments())
        t, ede, ymm = self.series.arrays()
        events = list(snap.events)
        self.events.check()
        self.scene3d.update(snap.world)
        for s in sessions:
            s.set_operator(view.holder in (None, s.source))
            for fn in s.refreshers:
                fn(view)
            if s.replay is None and s.panel is not None:
                s.panel.show_status(view, s.source)
                s.panel.show_plots(t, ede, ymm)
                s.panel.show_events(events)

    def _on_new_session(self, snap: EngineSnapshot) -> None:
        """The engine's parts were swapped (``ChooseSession``): rebuild what depends on them."""
        self._session_id = snap.session_id
        self.series.clear()
        self.lane.clear()
        self.live.reset(snap.resolution)
        self.scene3d.build(snap.world, self.live.plane)
        self._set_initial_camera()
        for s in self.all_sessions():
            if s.close_replay is not None:
                s.close_replay()
            build_client_gui(s)
            set_view(s, s.view)
            s.notify("New session", f"{snap.robot} in {snap.scene}, seed {snap.seed}", "info", 4)

    @property
    def ticks(self) -> int:
        """Status ticks done by the GUI thread."""
        return self.refresher.ticks

    def stop(self) -> None:
        """Stop the refresh thread and the server (idempotent)."""
        self.refresher.stop()
        self.server.stop()
