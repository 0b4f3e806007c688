"""The live viewer: a gRPC server that outlives sessions, plus the web viewer's files.

One hosting ``RecordingStream`` (it logs nothing) owns a ``GrpcServerSink``; each session's
stream sends to it through a ``GrpcSink``, so the viewer lists every session of the console
as its own recording and the ports stay bound from one session to the next.
"""

from __future__ import annotations

import logging

import rerun as rr

from app.backend.recording.errors import RecordingError
from app.backend.rerun_log.config import ViewerConfig, check_ports, grpc_uri, viewer_url

_log = logging.getLogger(__name__)


class LiveServer:
    """Hosts the gRPC server and the web viewer for the lifetime of the process."""

    def __init__(self, cfg: ViewerConfig, application_id: str) -> None:
        """Bind both ports.

        Raises:
            RecordingError: a port is in use or cannot be bound.
        """
        self.cfg = cfg
        check_ports(cfg)
        self._host = rr.RecordingStream(
            application_id, recording_id="ddpmi-live-server", send_properties=False
        )
        sink = rr.GrpcServerSink(
            cfg.bind,
            cfg.grpc_port,
            server_memory_limit=cfg.server_memory_limit,
            cors_allow_origin=list(cfg.cors_allow_origin) or None,
        )
        self._host.set_sinks(sink)
        # The hosting stream shows up in the viewer's list; say what it is (it stays empty).
        self._host.send_recording_name("ddpmi live server (sessions are listed beside it)")
        # serve_web_viewer has no bind argument in rerun-sdk 0.41: it listens on 0.0.0.0.
        try:
            rr.serve_web_viewer(web_port=cfg.web_port, open_browser=False, connect_to=grpc_uri(cfg))
        except Exception as exc:  # the bindings raise RuntimeError or ValueError
            self._host.disconnect()
            raise RecordingError(
                f"cannot serve the Rerun web viewer on port {cfg.web_port}: {exc}"
            ) from exc
        _log.warning(
            "Rerun web viewer listens on 0.0.0.0:%d (all interfaces; rerun-sdk 0.41 "
            "cannot bind it to %s); data is on %s",
            cfg.web_port,
            cfg.bind,
            grpc_uri(cfg),
        )

    @property
    def uri(self) -> str:
        """Where session streams send their data (``rerun+http://…/proxy``)."""
        host = "127.0.0.1" if self.cfg.bind in ("0.0.0.0", "::") else self.cfg.bind  # noqa: S104
        return f"rerun+http://{host}:{self.cfg.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """The URL an operator opens."""
        return viewer_url(self.cfg)

    def close(self) -> None:
        """Stop the gRPC server (the web viewer's files stay served until the process ends)."""
        self._host.disconnect()
