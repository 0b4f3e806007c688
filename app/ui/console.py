"""The viser console: server, per-browser sessions, clicks on the image, the refresh thread.

Thread model (see ../shared notes on viser): viser runs sync callbacks on its thread pool;
they only validate and submit commands to the engine. One GUI thread refreshes the live
image at ``image_hz`` (~25 Hz) and, every ``1/status_hz`` s (~10 Hz), the status, plots,
event log, roles and the 3-D view; it reads the engine's published state only.
"""

from __future__ import annotations

import logging
import pathlib
import threading
import time
from typing import Any

import viser

from app.backend import commands as c
from app.backend.netsafety import warn_if_public
from app.backend.telemetry import EngineState
from app.ui.client import ClientSession
from app.ui.config import GuiConfig
from app.ui.layout import VIEWS, build_client_gui, set_view, watch_canvas
from app.ui.live_image import LiveImage
from app.ui.notices import EventWatcher
from app.ui.pixel import ray_to_pixel
from app.ui.rolling import RollingSeries
from app.ui.scene3d import Scene3D
from app.ui.status_view import read_status

log = logging.getLogger(__name__)


def refuse_share_url(*_args: Any, **_kwargs: Any) -> None:
    """Replacement of ``ViserServer.request_share_url``: no public tunnel, ever."""
    log.warning("a browser asked for a public share link: refused (the console is local only)")


class Console:
    """The browser console over one :class:`~app.backend.engine.SessionEngine`."""

    def __init__(self, engine: Any, *, host: str = "127.0.0.1", port: int = 8080,
                 gui: GuiConfig | None = None, recordings_dir: str | pathlib.Path = "recordings",
                 rerun_url: str | None = None, rerun_note: str = "not running") -> None:  # fmt: skip
        """Start the viser server (bound before this returns) and the refresh thread.

        Args:
            engine: the session engine (its loop runs elsewhere).
            host: bind address (127.0.0.1 unless the operator says otherwise).
            port: GUI port; viser moves to the next free one when taken (see :attr:`port`).
            gui: refresh rates and looks.
            recordings_dir: the folder the *Recordings* tab lists.
            rerun_url: URL of the live Rerun viewer, shown as a link (None: ``rerun_note``).
            rerun_note: why there is no Rerun viewer.
        """
        logging.getLogger("websockets").setLevel(logging.CRITICAL)
        warn_if_public("GUI", host)
        self.engine = engine
        self.gui = gui or GuiConfig()
        self.recordings_dir = pathlib.Path(recordings_dir)
        self.rerun_url, self.rerun_note = rerun_url, rerun_note
        self.server = viser.ViserServer(host=host, port=port, label="DD-PMI console", verbose=False)
        # A share request from any browser would open a public tunnel: refuse it (the
        # handler looks the method up on the instance at call time).
        self.server.request_share_url = refuse_share_url  # type: ignore[method-assign]
        self.server.gui.configure_theme(show_logo=False, show_share_button=False,
                                        control_width="medium")  # fmt: skip
        self.server.gui.main_panel.dock_right()
        self.sessions: dict[int, ClientSession] = {}
        self._sessions_lock = threading.Lock()
        self.series = RollingSeries(self.gui.plot_points)
        self.events = EventWatcher(self)
        self.live = LiveImage(self.server, tuple(engine.parts.resolution), scale=self.gui.image_scale,
                              jpeg_quality=self.gui.jpeg_quality, trace_points=self.gui.trace_points)  # fmt: skip
        self.scene3d = Scene3D(self.server)
        self._parts = engine.parts
        self.scene3d.build(engine.parts.world, self.live.plane)
        self._set_initial_camera()
        self.server.scene.on_click()(self._on_click)
        estop = self.server.gui.add_command("E-STOP", description="Emergency stop (Escape)",
                                            hotkey="escape", icon=viser.Icon.HAND_STOP)  # fmt: skip
        estop.on_trigger(lambda ev: self.estop(ev.client_id))
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._stop = threading.Event()
        self.ticks = 0
        self._thread = threading.Thread(target=self._run, name="ddpmi-gui", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ server facts
    @property
    def port(self) -> int:
        """The port actually bound (viser skips to the next free one when asked for a busy one)."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """``http://host:port``."""
        return f"http://{self.server.get_host()}:{self.port}"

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
        if self.engine.arbiter.holder is None:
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
        if self.engine.arbiter.holder == s.source:
            # Deadman: the operator is gone, so autonomous motion pauses before control is freed.
            if self.engine.state in (EngineState.RUNNING, EngineState.CONVERGED):
                self.engine.submit(c.Pause(source=s.source))
            self.engine.submit(c.ReleaseControl(source=s.source))
            self.engine.arbiter.forget(s.source)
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
            s.notify("Replay", "Clicks do not command the robot during a replay: Back to live first.",
                     "warning", 4)  # fmt: skip
            return
        holder = self.engine.arbiter.holder
        if holder not in (None, s.source):
            s.notify(
                "Read-only", f"{holder} has control: take control to set targets.", "warning", 4
            )
            return
        s.rapid_click()
        out = s.tool.click(hit, tuple(self.engine.nogo))
        self.live.set_draft(s.tool.draft())
        if out.notice:
            s.notify("Click", out.notice, "info" if hit.inside else "warning", 4)
        if out.command is not None:
            s.submit(out.command)

    # ------------------------------------------------------------------ refresh thread
    def _run(self) -> None:
        period = 1.0 / self.gui.image_hz
        every = max(1, round(self.gui.image_hz / self.gui.status_hz))
        last = time.monotonic()
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                self._tick(t0 - last, self.ticks % every == 0)
            except Exception:  # noqa: BLE001 - the GUI thread must survive anything
                log.exception("GUI refresh failed")
            last = t0
            self.ticks += 1
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def _tick(self, dt: float, status: bool) -> None:
        if self.engine.parts is not self._parts:
            self._on_new_session()
        self.live.refresh(self.engine)
        sessions = self.all_sessions()
        for s in sessions:
            if s.replay is not None:
                s.replay.tick(dt)
        if not status:
            return
        view = read_status(self.engine)
        if self.engine.latest is not None:
            self.series.add(view.step, view.t_s, view.ede, view.ymm)
        t, ede, ymm = self.series.arrays()
        events = self.engine.recent_events(self.gui.events_shown)
        self.events.check()
        self.scene3d.update(self.engine.parts.world)
        for s in sessions:
            s.set_operator(view.holder in (None, s.source))
            for fn in s.refreshers:
                fn(view)
            if s.replay is None and s.panel is not None:
                s.panel.show_status(view, s.source)
                s.panel.show_plots(t, ede, ymm)
                s.panel.show_events(events)

    def _on_new_session(self) -> None:
        """The engine's parts were swapped (``ChooseSession``): rebuild what depends on them."""
        parts = self._parts = self.engine.parts
        self.series.clear()
        self.live.reset(tuple(parts.resolution))
        self.scene3d.build(parts.world, self.live.plane)
        self._set_initial_camera()
        for s in self.all_sessions():
            if s.close_replay is not None:
                s.close_replay()
            build_client_gui(s)
            set_view(s, s.view)
            s.notify("New session", f"{parts.robot} in {parts.scene}, seed {parts.seed}", "info", 4)

    def stop(self) -> None:
        """Stop the refresh thread and the server (idempotent)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
        self._thread = None
        self.server.stop()
