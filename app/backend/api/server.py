"""The FastAPI service: every route builds an engine command and submits it to the same
queue as the GUI's, so the API can do nothing the console could not.

Errors: malformed bodies and values the engine refuses (a target outside the image, a
NaN) answer 422 with a message and change nothing; a command that the current state
does not allow answers 409; a source without control answers 403.
Bound to 127.0.0.1 unless told otherwise (see :func:`serve_api`). With an
:class:`~app.backend.access.AccessPolicy` (the console always passes one) every request needs
the console's token and a foreign Origin or Host is refused (401/403) before any route runs.
``/docs`` (Swagger UI) and ``/redoc`` load their scripts from this server, never a CDN.
"""

from __future__ import annotations

import asyncio
import logging
import pathlib
import threading
from typing import Annotated, Any

from fastapi import FastAPI, Header, HTTPException, WebSocket, WebSocketDisconnect
from fastapi_offline import FastAPIOffline
from pydantic import FiniteFloat

from app.backend.access import AccessMiddleware, AccessPolicy
from app.backend.api.models import (
    ACCESS,
    COMMAND,
    CommandResponse,
    ControlBody,
    CurvatureBody,
    EnableBody,
    JogBody,
    MixedBody,
    ModeBody,
    NoGoBody,
    ParamsBody,
    ParamsModel,
    PathBody,
    PointsBody,
    SensorTargetBody,
    SessionBody,
    ShapeBody,
    StateModel,
    TargetBody,
    WaypointsBody,
    errors,
)
from app.backend.engine import SessionEngine
from app.backend.engine import commands as c
from app.backend.recording.index import RecordingNameError, list_recordings, recording_info

log = logging.getLogger(__name__)

_STATUS = {"invalid": 422, "denied": 403, "conflict": 409, "timeout": 504, "error": 500}


Client = Annotated[str | None, Header(alias="X-DDPMI-Client", max_length=64)]


def create_app(
    engine: SessionEngine,
    *,
    recordings_dir: str | pathlib.Path = "recordings",
    access: AccessPolicy | None = None,
) -> FastAPI:
    """The API over one session engine; ``access``: token, Origin and Host checks (None: none,
    for in-process tests)."""
    app = FastAPIOffline(
        title="ddpmi-console", version="0.1.0", description=__doc__, static_url="/docs-static"
    )
    if access is not None:
        app.add_middleware(AccessMiddleware, policy=access)
    rec_dir = pathlib.Path(recordings_dir)

    def send(cmd: c.Command) -> CommandResponse:
        res = engine.submit_wait(cmd, timeout_s=10.0)
        if not res.ok:
            raise HTTPException(status_code=_STATUS.get(res.code, 409), detail=res.message)
        return CommandResponse(ok=True, message=res.message)

    def src(client: str | None) -> str:
        return f"api:{client}" if client else "api"

    @app.get("/api/state", response_model=StateModel, responses=errors(*ACCESS))
    def get_state() -> dict[str, Any]:
        """Mode, state, phase, step, EDE, YMM, Ĵ, θ, target and recent events."""
        return engine.snapshot().as_json()

    @app.post("/api/session", responses=errors(*COMMAND))
    def post_session(body: SessionBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Rebuild the session on another robot, scene or seed (not while running)."""
        return send(
            c.ChooseSession(
                robot=body.robot,
                scene=body.scene,
                seed=body.seed,
                tracker=body.tracker,
                source=src(x_ddpmi_client),
            )
        )

    @app.post("/api/points", responses=errors(*COMMAND))
    def post_points(body: PointsBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Pick the LK feature points ``{"points": [[u, v], ...]}`` (an LK session only)."""
        return send(
            c.PickPoints(points=tuple(tuple(p) for p in body.points), source=src(x_ddpmi_client))
        )

    @app.post("/api/target", responses=errors(*COMMAND))
    def post_target(
        body: TargetBody | WaypointsBody | list[tuple[FiniteFloat, FiniteFloat]],
        x_ddpmi_client: Client = None,
    ) -> CommandResponse:
        """``{u, v}``, ``{"waypoints": [[u, v], ...]}`` or a bare list of ``[u, v]``."""
        if isinstance(body, TargetBody):
            return send(c.SetTarget(u=body.u, v=body.v, source=src(x_ddpmi_client)))
        points = body.waypoints if isinstance(body, WaypointsBody) else body
        if not points:
            raise HTTPException(status_code=422, detail="a waypoint list needs at least one point")
        return send(
            c.SetWaypoints(points=tuple(tuple(p) for p in points), source=src(x_ddpmi_client))
        )

    @app.post("/api/curvature", responses=errors(*COMMAND))
    def post_curvature(body: CurvatureBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """``{radius_px}`` or ``{kappa}``."""
        return send(
            c.SetCurvature(radius_px=body.radius_px, kappa=body.kappa, source=src(x_ddpmi_client))
        )

    @app.post("/api/shape", responses=errors(*COMMAND))
    def post_shape(body: ShapeBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """S-shape goal (two signed radii, px; ``inf`` for a straight segment)."""
        return send(c.SetShape(radii=tuple(body.radii), eps=body.eps, source=src(x_ddpmi_client)))

    @app.post("/api/mixed", responses=errors(*COMMAND))
    def post_mixed(body: MixedBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Tip here, with this bend."""
        return send(
            c.SetMixed(
                u=body.u,
                v=body.v,
                radius_px=body.radius_px,
                curvature_weight=body.curvature_weight,
                source=src(x_ddpmi_client),
            )
        )

    @app.post("/api/sensor_target", responses=errors(*COMMAND))
    def post_sensor_target(
        body: SensorTargetBody, x_ddpmi_client: Client = None
    ) -> CommandResponse:
        """3-D goal for sensor feedback sessions, mm in the sensor frame."""
        return send(
            c.SetSensorTarget(
                x=body.x, y=body.y, z=body.z, eps=body.eps, source=src(x_ddpmi_client)
            )
        )

    @app.post("/api/path", responses=errors(*COMMAND))
    def post_path(body: PathBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Follow a moving target (rows ``[t_s, u, v]``, strictly increasing time)."""
        return send(
            c.SetPath(
                points=tuple(tuple(r) for r in body.points),
                dynamic=body.dynamic,
                source=src(x_ddpmi_client),
            )
        )

    simple = {
        "start": c.Start,
        "pause": c.Pause,
        "resume": c.Resume,
        "stop": c.Stop,
        "estop": c.EStop,
        "home": c.Home,
        "disable": c.Disable,
        "release": c.ReleaseControl,
    }
    for name, cls in simple.items():
        _add_simple(app, name, cls, send, src)

    @app.post("/api/enable", responses=errors(*COMMAND))
    def post_enable(
        body: EnableBody | None = None, x_ddpmi_client: Client = None
    ) -> CommandResponse:
        """Enable (clears E-stop and FAULT) and home the arm."""
        home = True if body is None else body.home
        return send(c.Enable(home=home, source=src(x_ddpmi_client)))

    @app.post("/api/jog", responses=errors(*COMMAND))
    def post_jog(body: JogBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Teleop jog of one joint."""
        return send(c.Jog(joint=body.joint, delta=body.delta, source=src(x_ddpmi_client)))

    @app.post("/api/mode", responses=errors(*COMMAND))
    def post_mode(body: ModeBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Switch teleop / autonomy (smooth hand-over)."""
        return send(c.SetMode(mode=body.mode, source=src(x_ddpmi_client)))

    @app.post("/api/control", responses=errors(*COMMAND))
    def post_control(
        body: ControlBody | None = None, x_ddpmi_client: Client = None
    ) -> CommandResponse:
        """Acquire control (``force`` hands it over)."""
        force = bool(body and body.force)
        return send(c.AcquireControl(force=force, source=src(x_ddpmi_client)))

    @app.post("/api/nogo", responses=errors(*COMMAND))
    def post_nogo(body: NoGoBody, x_ddpmi_client: Client = None) -> CommandResponse:
        """Replace the no-go rectangles."""
        return send(
            c.SetNoGo(rects=tuple(tuple(r) for r in body.rects), source=src(x_ddpmi_client))
        )

    @app.get("/api/params", response_model=ParamsModel, responses=errors(*ACCESS))
    def get_params() -> dict[str, Any]:
        """The controller parameters in force."""
        return _params_dict(engine.controller_config)

    @app.put("/api/params", response_model=ParamsModel, responses=errors(*COMMAND))
    def put_params(body: ParamsBody, x_ddpmi_client: Client = None) -> dict[str, Any]:
        """Change parameters; returns the parameters in force."""
        step_max = None if body.step_max is None else tuple(body.step_max)
        send(
            c.SetParams(
                beta=body.beta,
                j0_mode=body.j0_mode,
                j0_scale=body.j0_scale,
                step_max=step_max,
                eps_px=body.eps_px,
                filter_lambda=body.filter_lambda,
                qp_backend=body.qp_backend,
                source=src(x_ddpmi_client),
            )
        )
        return _params_dict(engine.controller_config)

    @app.get("/api/recordings", responses=errors(*ACCESS))
    def get_recordings() -> list[dict[str, Any]]:
        """Recordings in the recordings folder, newest first."""
        return list_recordings(rec_dir)

    @app.get("/api/recordings/{name}", responses=errors(*ACCESS, 400, 404))
    def get_recording(name: str) -> dict[str, Any]:
        """One recording's manifest (names outside the recordings folder are refused)."""
        try:
            return recording_info(rec_dir, name)
        except RecordingNameError as exc:
            raise HTTPException(status_code=400, detail=str(exc)) from None
        except FileNotFoundError as exc:
            raise HTTPException(status_code=404, detail=str(exc)) from None

    @app.websocket("/api/stream")
    async def stream(ws: WebSocket, hz: float = 15.0) -> None:
        """The state at ``hz`` (10..30 Hz) until the client leaves."""
        await ws.accept()
        period = 1.0 / min(30.0, max(10.0, hz))
        try:
            while True:
                await ws.send_json(engine.snapshot(events=5).as_json())
                await asyncio.sleep(period)
        except (WebSocketDisconnect, RuntimeError):
            return

    return app


def _add_simple(app: FastAPI, name: str, cls: type, send, src) -> None:
    def route(x_ddpmi_client: Client = None) -> CommandResponse:
        return send(cls(source=src(x_ddpmi_client)))

    route.__name__ = f"post_{name}"
    route.__doc__ = (cls.__doc__ or name).strip().splitlines()[0]
    app.post(f"/api/{name}", responses=errors(*COMMAND))(route)


def _params_dict(cfg: Any) -> dict[str, Any]:
    return {
        "beta": cfg.beta,
        "j0_mode": cfg.j0.mode,
        "j0_scale": cfg.j0.scale,
        "step_max": list(cfg.step_max) if cfg.step_max is not None else None,
        "eps_px": cfg.eps,
        "filter_lambda": cfg.filter_lambda,
        "qp_backend": cfg.qp_backend,
        "period_s": cfg.period_s,
        "stall_reprobe": cfg.stall_reprobe,
        "gate_fraction": cfg.gate_fraction,
    }


class ApiServer:
    """uvicorn in a thread; ``port=0`` picks a free port (read :attr:`port` after start)."""

    def __init__(self, app: FastAPI, *, host: str = "127.0.0.1", port: int = 8000) -> None:
        import uvicorn

        from app.backend.api.netsafety import warn_if_public

        warn_if_public("API", host)
        self.config = uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="off")
        self.server = uvicorn.Server(self.config)
        self._thread: threading.Thread | None = None

    def start(self, timeout_s: float = 10.0) -> ApiServer:
        """Start serving; returns once the socket is bound."""
        self._thread = threading.Thread(target=self.server.run, name="ddpmi-api", daemon=True)
        self._thread.start()
        import time

        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError(
                    f"the API server did not start on {self.config.host}:{self.config.port}"
                )
            time.sleep(0.01)
        return self

    @property
    def port(self) -> int:
        """The bound port."""
        for server in self.server.servers:
            for sock in server.sockets:
                return int(sock.getsockname()[1])
        return int(self.config.port)

    @property
    def url(self) -> str:
        """``http://host:port``."""
        return f"http://{self.config.host}:{self.port}"

    def stop(self) -> None:
        """Stop serving (idempotent)."""
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
