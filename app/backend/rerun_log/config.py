"""Settings of the Rerun logger and of the live web viewer, and the viewer's URL."""

from __future__ import annotations

import dataclasses
import socket
import urllib.parse
from typing import Literal


@dataclasses.dataclass(frozen=True)
class ViewerConfig:
    """Where the live viewer is served; both servers bind ``bind`` (loopback by default).

    The web viewer's port was 9090 before, rosbridge's default port (and Prometheus'): it
    is 9877 now.
    """

    web_port: int = 9877
    """HTTP port of the web viewer (static files)."""
    grpc_port: int = 9876
    """gRPC port the viewer pulls the data from."""
    bind: str = "127.0.0.1"
    """Address the gRPC server binds (``0.0.0.0`` for remote operators)."""
    host: str = "127.0.0.1"
    """Host name written into the viewer URL (what the operator's browser can reach)."""
    server_memory_limit: str = "256KiB"
    """Memory the gRPC server keeps for late viewers; the oldest data goes first. Small on
    purpose: a viewer ingests all of it before it follows the live edge (256 KiB is about
    10 s of the thinned live stream; with 1 MiB a viewer opened 10 s into a session started
    ~35 s in the past and stayed there). The ``.rrd`` keeps everything."""
    newest_first: bool = True
    """A viewer that connects late gets the newest buffered data first (rerun-sdk's
    ``newest_first``; measured, it did not by itself make the viewer start at "now")."""
    cors_allow_origin: tuple[str, ...] = ()
    """Extra browser origins allowed to pull data, e.g. ``("http://console-pc:9877",)``
    (rerun-sdk 0.41 always allows localhost and rerun.io besides)."""


@dataclasses.dataclass(frozen=True)
class LiveStreamConfig:
    """What the live viewer is sent; the ``.rrd`` keeps every step and frame regardless.

    The web viewer ingests new data once per frame it draws, and in headless Chromium with
    software rendering a frame of the console's layout took about a second: sent every step
    in 0.2 s chunks (16 entities, ~80 chunks/s), the viewer fell further behind the longer
    the session ran (``ddpmi bench rerun``). So the live stream is a separate, thinned
    stream of the same recording: fewer, larger chunks and fewer camera frames.
    """

    thin: bool = True
    """Send the live viewer the thinned stream below; False: exactly what the ``.rrd`` gets."""
    batch_s: float = 4.0
    """Batch period of the live stream, s: one chunk per entity per period. The viewer
    ingests messages (chunks) for at most 10 ms per frame it draws (1-3 s per frame here):
    with 1 s chunks it took ~5 of the engine's 15 steps/s, with 2 s nearly all but it never
    caught up after its start, with 4 s it caught up within ~70 s and stayed 3-7 s behind.
    The view updates at this period."""
    image_hz: float = 0.5
    """Camera frames per second sent live (their overlays with them); 0: none. The console's
    GUI shows the camera live; this is the monitor's thumbnail."""
    trace: bool = True
    """Send the tip trace (a polyline of ``trace_length`` points, re-sent with each frame)."""


@dataclasses.dataclass(frozen=True)
class RerunLogConfig:
    """What is logged to Rerun and how the camera is encoded."""

    video: Literal["h264", "jpeg"] = "jpeg"
    """Camera encoding: JPEG ``EncodedImage`` (the MCAP's bytes, no extra encoding; shown
    reliably by the web viewer) or H.264 ``VideoStream`` (5-7x smaller frames, +1.4 ms CPU
    per frame; the web viewer in headless Chromium often did not display it)."""
    jpeg_quality: int = 75
    """JPEG quality 1-100 (used when ``video == "jpeg"``)."""
    h264_crf: int = 23
    """x264 constant rate factor (lower = better and bigger)."""
    keyframe_interval: int = 25
    """Frames between H.264 keyframes (scrubbing cost in the viewer)."""
    trace_length: int = 300
    """Tip positions kept in the trajectory trace."""
    flush_tick_s: float = 0.2
    """Rerun batcher tick, s (viewer latency vs. chunk overhead in the .rrd)."""
    optimize_rrd: bool = True
    """Compact the ``.rrd`` when the session closes (``rerun rrd optimize``; ~2-3x smaller)."""
    application_id: str = "ddpmi_console"
    """Rerun application id (the viewer keys its layout by it)."""
    log_truth: bool = True
    """Also draw the simulator's ground-truth feature pixels when present."""
    live: LiveStreamConfig = dataclasses.field(default_factory=LiveStreamConfig)
    """What the live viewer gets (a thinned copy of the recording)."""


def grpc_uri(cfg: ViewerConfig) -> str:
    """``rerun+http://host:grpc_port/proxy``: what viewers and SDKs connect to."""
    return f"rerun+http://{cfg.host}:{cfg.grpc_port}/proxy"


def viewer_url(cfg: ViewerConfig) -> str:
    """The web viewer URL with the live stream preselected, e.g.
    ``http://127.0.0.1:9877/?url=rerun%2Bhttp://127.0.0.1:9876/proxy``."""
    return f"http://{cfg.host}:{cfg.web_port}/?url={urllib.parse.quote(grpc_uri(cfg), safe=':/')}"


def check_ports(cfg: ViewerConfig) -> None:
    """Fail early, with a message naming the port, when a viewer port is taken.

    Raises:
        RecordingError: the gRPC or the web port cannot be bound.
    """
    from app.backend.recording.errors import RecordingError

    for host, port, what in (
        (cfg.bind, cfg.grpc_port, "Rerun gRPC"),
        (cfg.bind, cfg.web_port, "Rerun web viewer"),
    ):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, port))
            except OSError as exc:
                raise RecordingError(
                    f"{what} port {port} on {host} is not available "
                    f"({exc.strerror}); choose another one"
                ) from exc
