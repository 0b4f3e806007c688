"""The live viewer: a gRPC server that outlives sessions, plus the web viewer's files.

One hosting ``RecordingStream`` (it logs nothing) owns a ``GrpcServerSink``; each session's
stream sends to it through a ``GrpcSink``, so the viewer lists every session of the console
as its own recording and the ports stay bound from one session to the next.

The web viewer's files are served by the rerun binary that rerun-sdk bundles
(``rerun --serve-web --bind 127.0.0.1 --web-viewer-port P <grpc url>``; given the URL it
starts no gRPC server of its own), in its own process group: ``rr.serve_web_viewer`` has no
bind parameter in rerun-sdk 0.41 and listened on all interfaces. The gRPC server binds
``bind`` too; its CORS list cannot be narrowed in rerun-sdk 0.41 (``cors_allow_origin`` only
adds to localhost and rerun.io): a page can read the live data, never command the robot.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import threading
import time

import rerun as rr

from app.backend.recording.errors import RecordingError
from app.backend.rerun_log.config import ViewerConfig, check_ports, grpc_uri, viewer_url

_log = logging.getLogger(__name__)

#: Seconds the web viewer's process may take to bind its port (a loaded machine).
START_TIMEOUT_S = 60.0


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the process that started it dies (Linux)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class LiveServer:
    """Hosts the gRPC server and the web viewer for the lifetime of the process."""

    def __init__(self, cfg: ViewerConfig, application_id: str) -> None:
        """Bind both ports.

        Raises:
            RecordingError: a port is in use or cannot be bound, or the viewer did not start.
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
            newest_first=cfg.newest_first,
            cors_allow_origin=list(cfg.cors_allow_origin) or None,
        )
        self._host.set_sinks(sink)
        # The hosting stream shows up in the viewer's list; say what it is (it stays empty).
        self._host.send_recording_name("ddpmi live server (sessions are listed beside it)")
        try:
            self._web = self._start_web_viewer()
        except RecordingError:
            self._host.disconnect()
            raise

    def _start_web_viewer(self) -> subprocess.Popen:
        from app.backend.rerun_log.cli import RerunCliMissing, rerun_binary, rerun_env

        cfg = self.cfg
        try:
            cmd = [
                rerun_binary(),
                "--serve-web",
                "--bind",
                cfg.bind,
                "--web-viewer-port",
                str(cfg.web_port),
                grpc_uri(cfg),
            ]
        except RerunCliMissing as exc:
            raise RecordingError(f"cannot serve the Rerun web viewer: {exc}") from exc
        # PR_SET_PDEATHSIG fires when the *thread* that forked exits: only from the main one.
        main = threading.current_thread() is threading.main_thread()
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=rerun_env(),
            preexec_fn=_die_with_parent if main else None,  # noqa: PLW1509
            start_new_session=True,
        )
        host = "127.0.0.1" if cfg.bind in ("0.0.0.0", "::") else cfg.bind  # noqa: S104
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RecordingError(
                    f"the Rerun web viewer exited (code {proc.returncode}) instead of serving "
                    f"port {cfg.web_port}"
                )
            with socket.socket() as s:
                if s.connect_ex((host, cfg.web_port)) == 0:
                    return proc
            time.sleep(0.05)
        _stop(proc)
        raise RecordingError(f"the Rerun web viewer did not bind port {cfg.web_port}")

    @property
    def uri(self) -> str:
        """Where session streams send their data (``rerun+http://…/proxy``)."""
        host = "127.0.0.1" if self.cfg.bind in ("0.0.0.0", "::") else self.cfg.bind  # noqa: S104
        return f"rerun+http://{host}:{self.cfg.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """The URL an operator opens."""
        return viewer_url(self.cfg)

    @property
    def web_pid(self) -> int:
        """Process id of the web viewer's server."""
        return self._web.pid

    def close(self) -> None:
        """Stop the web viewer and the gRPC server (idempotent)."""
        _stop(self._web)
        self._host.disconnect()


def _stop(proc: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """Terminate ``proc``'s process group, then kill it if it lingers."""
    if proc.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout_s)
            return
        except subprocess.TimeoutExpired:
            continue
