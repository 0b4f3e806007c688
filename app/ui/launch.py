"""Everything ``ddpmi console`` runs in one process, started and stopped in order.

Start: session parts (real-time simulator by default) -> engine -> recorder with the live
Rerun viewer -> engine loop -> FastAPI -> viser GUI. Stop, in reverse: GUI, API, engine
(loop stopped, arm held, the open recording closed through its sink), recorder process.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import TYPE_CHECKING, Any

from app.ui.config import ConsoleConfig

if TYPE_CHECKING:
    from app.backend.engine import SessionEngine

log = logging.getLogger(__name__)


@dataclasses.dataclass
class ConsoleUrls:
    """Where the operator finds each part."""

    gui: str
    """The viser console, with the token (``http://127.0.0.1:8080/?token=…``)."""
    api: str
    """The FastAPI service, ``http://host:port`` (send the token with every request)."""
    docs: str
    """The API's Swagger UI, with the token."""
    token: str | None
    """The console's secret (None with ``--no-auth``)."""
    rerun: str | None
    """The live Rerun web viewer, or None."""
    rerun_note: str
    """Why there is no Rerun viewer (empty when there is one)."""


class ConsoleApp:
    """Engine, recorder, API and GUI of one console (see the module docstring)."""

    def __init__(self, cfg: ConsoleConfig) -> None:
        self.cfg = cfg
        self.engine: SessionEngine | None = None
        self.recorder: Any = None
        self.recording: Any = None
        self.api: Any = None
        self.console: Any = None
        self.urls: ConsoleUrls | None = None
        self.access: Any = None

    def start(self) -> ConsoleUrls:
        """Start every part; on failure what was started is stopped again.

        Raises:
            ValueError: bad options (unknown method, scene or robot).
            RuntimeError: a server could not start.
        """
        try:
            return self._start()
        except BaseException:
            self.stop()
            raise

    def _start(self) -> ConsoleUrls:
        from app.backend.access import AccessPolicy, warn_no_auth
        from app.backend.api.server import ApiServer, create_app
        from app.backend.engine import SessionEngine
        from app.backend.session.factory import build_parts
        from app.backend.session.presets import method_config
        from app.ui.console import Console

        cfg = self.cfg
        hz = cfg.engine.control_hz
        parts, factory = build_parts(
            cfg.arm,
            cfg.robot,
            cfg.scene,
            cfg.seed,
            render=True,
            realtime=cfg.arm == "sim",
            control_hz=hz,
            crtk_config=cfg.crtk,
            feedback=cfg.feedback,
            sensor_noise_mm=cfg.sensor_noise_mm,
            video=cfg.video(),
        )
        try:
            ctrl = method_config(
                cfg.method,
                cfg.robot,
                len(parts.arm.joint_names),
                period_s=1.0 / hz,
            )
            if cfg.step_scale != 1.0:
                bounds = tuple(x * cfg.step_scale for x in ctrl.step_max or ())
                ctrl = dataclasses.replace(ctrl, step_max=bounds or None)
        except ValueError:
            parts.close()
            raise
        engine_cfg = dataclasses.replace(cfg.engine, method=cfg.method)
        self.engine = SessionEngine(parts, ctrl, engine_cfg, factory=factory)
        rerun_url, note = self._start_recording()
        self.engine.start_loop()
        self.access = access = AccessPolicy.generate(cfg.host, auth=not cfg.no_auth)
        if cfg.no_auth:
            warn_no_auth()
        app = create_app(self.engine, recordings_dir=cfg.recordings, access=access)
        self.api = ApiServer(app, host=cfg.host, port=cfg.api_port).start()
        access.add_port(self.api.port)
        self.console = Console(
            self.engine,
            host=cfg.host,
            port=cfg.port,
            gui=cfg.gui,
            recordings_dir=cfg.recordings,
            rerun_url=rerun_url,
            rerun_note=note,
            access=access,
        )
        self.urls = ConsoleUrls(
            self.console.operator_url,
            self.api.url,
            access.url(self.api.url, "/docs"),
            access.token,
            rerun_url,
            note,
        )
        return self.urls

    def _start_recording(self) -> tuple[str | None, str]:
        """Recorder + live viewer; a busy viewer port degrades to files only."""
        if not self.cfg.record:
            return None, "off (--no-record: no recording and no live viewer)"
        from app.backend.recording import Recorder, RecorderConfig, RecordingError
        from app.backend.rerun_log.config import RerunLogConfig, ViewerConfig
        from app.ui.session_recording import SessionRecording

        cfg = self.cfg
        viewer = ViewerConfig(web_port=cfg.rerun_port, grpc_port=cfg.rerun_grpc_port)
        rerun = RerunLogConfig(live=cfg.live)
        note = ""
        try:
            self.recorder = Recorder(
                RecorderConfig(root=cfg.recordings, viewer=viewer, rerun=rerun)
            )
            self.recorder.start()
        except RecordingError as exc:
            note = f"not available ({exc}); recording to files only"
            log.warning("Rerun viewer: %s", note)
            self.recorder = Recorder(RecorderConfig(root=cfg.recordings, viewer=None, rerun=rerun))
            try:
                self.recorder.start()
            except RecordingError as exc2:
                self.recorder = None
                log.error("recording is off: %s", exc2)
                return None, f"off: the recorder did not start ({exc2})"
        self.recording = SessionRecording(self.engine, self.recorder)
        self.recording.start()
        return self.recorder.viewer_url, note

    def _release_recorder_queue(self) -> None:
        """Let the process exit even if the logger died with steps still queued.

        A ``multiprocessing`` queue joins its feeder thread at exit; when the logger has
        gone (e.g. a SIGTERM to the whole process group ends it first), nobody drains the
        pipe and that join blocks forever. Whatever is still queued cannot be recorded.
        """
        q = getattr(self.recorder, "_q", None) if self.recorder is not None else None
        if q is not None:
            q.cancel_join_thread()

    def stop(self) -> None:
        """Stop everything that was started, in reverse order; idempotent, never raises."""
        steps = [
            ("GUI", lambda: self.console and self.console.stop()),
            ("API", lambda: self.api and self.api.stop()),
            ("recording watcher", lambda: self.recording and self.recording.stop()),
            ("engine", lambda: self.engine and self.engine.close()),
            ("recorder", lambda: self.recorder and self.recorder.shutdown()),
            ("recorder queue", self._release_recorder_queue),
        ]
        for what, fn in steps:
            try:
                fn()
            except Exception as exc:  # noqa: BLE001 - shutting down must go on
                log.error("stopping the %s failed: %s", what, exc)
        self.console = self.api = self.recording = self.engine = self.recorder = None
