"""Options of ``ddpmi console`` and of the GUI it serves."""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Literal

from app.backend.crtk.session import CrtkSessionConfig
from app.backend.engine.config import CONSOLE_CONTROL_HZ, EngineConfig
from app.backend.rerun_log.config import LiveStreamConfig
from app.backend.session.video import VideoOptions
from app.interfaces.robots import RobotName


@dataclasses.dataclass(frozen=True)
class GuiConfig:
    """How the viser GUI looks and how often it refreshes."""

    image_hz: float = 30.0
    """Most live images per second pushed to browsers, Hz. Every new camera frame (25 Hz) is
    pushed once, as it arrives; one arriving sooner than 1/image_hz after the previous push
    waits (the newest waiting frame wins). Also the replay's frame tick."""
    status_hz: float = 10.0
    """Status, plots and event log refresh, Hz."""
    plot_points: int = 600
    """Points kept in the rolling EDE and YMM plots (at 10 Hz: one minute)."""
    trace_points: int = 300
    """Tip positions kept in the trajectory trace."""
    image_scale: int = 2
    """Integer upscale of the camera image before overlays are drawn (legibility)."""
    jpeg_quality: int = 80
    """JPEG quality of the image sent to browsers, 1-100."""
    events_shown: int = 12
    """Event-log lines shown."""
    rapid_click_s: float = 0.5
    """A click this soon (s) after the previous one raises a notice (the newest still counts).
    viser's client already merges clicks within its 20 ms send throttle (longer while the
    browser is busy): of those only the newest reaches the server."""
    jog_step: float = 0.01
    """Default teleop jog increment, in the joint's unit (rad or m)."""

    def __post_init__(self) -> None:
        if not (0 < self.image_hz <= 60 and 0 < self.status_hz <= 30):
            raise ValueError("image_hz must be in (0, 60] and status_hz in (0, 30]")
        if self.image_scale < 1 or not 1 <= self.jpeg_quality <= 100:
            raise ValueError("image_scale must be >= 1 and jpeg_quality in 1..100")


@dataclasses.dataclass(frozen=True)
class ConsoleConfig:
    """``ddpmi console``: engine, GUI, API and Rerun viewer in one process."""

    robot: RobotName = "endowrist5"
    """Which manipulator."""
    scene: str = "free"
    """Built-in scene name or path to a scene .toml file."""
    arm: Literal["sim", "crtk"] = "sim"
    """``sim``: the embedded MuJoCo robot (real time); ``crtk``: a dVRK over CRTK."""
    feedback: Literal["camera", "em", "fbg"] = "camera"
    """Feature source: the camera (image clicks set goals), or a simulated 3-D sensor in its
    own frame, mm (``em`` tracker coils, ``fbg`` shape-sensing fibre; ``--arm sim`` only): the
    GUI then takes the goal as x, y, z."""
    sensor_noise_mm: float | None = None
    """With ``--feedback em|fbg``: the sensor's noise, mm (EM per-axis σ, FBG σ at the tip;
    None: the defaults of sim.sensors)."""
    camera: str = "auto"
    """Frames from ``sim`` (the simulator's camera), ``ros[:<topic>]`` or ``opencv:<spec>``
    (device index, device path, video file, RTSP/HTTP URL); ``auto``: sim, or the CRTK
    camera topic with ``--arm crtk``. Shown in the GUI's status."""
    tracker: Literal["auto", "markers", "lk"] = "auto"
    """``markers`` (colour bands), ``lk`` (Lucas-Kanade on points picked on the image) or
    ``auto`` (markers on the simulator's banded instrument, else LK)."""
    points: str | None = None
    """LK feature points to start with, ``"u,v;u,v;..."`` px base to tip (None: the
    simulator's true points, or pick them in the GUI)."""
    appearance: Literal["auto", "markers", "metal"] = "auto"
    """Simulated instrument look: colour ``markers``, bare ``metal`` (LK), or ``auto``."""
    method: Literal["ddpmi", "paper"] = "ddpmi"
    """Controller preset: ddpmi (our default) or paper (the paper's configuration)."""
    step_scale: float = 1.0
    """Factor on the starting robot's preset per-step joint bounds Δθmax (a robot chosen later
    gets its plain preset). With `bench reach` on the EndoWrist x2 took a median 3.5 s instead
    of 4.1 s; the jump gate allows 12 px of tip motion per step at 320 px."""
    seed: int = 0
    """Random seed (camera perturbation, noise)."""
    host: str = "127.0.0.1"
    """Address the GUI and the API bind; anything but loopback is reachable from the network."""
    no_auth: bool = False
    """Serve the GUI and the API without the per-console token (any local program or page
    that passes the Origin and Host checks may then move the robot; a warning is printed)."""
    port: int = 8080
    """GUI port (viser moves to the next free port when it is taken; the bound one is printed)."""
    api_port: int = 8000
    """FastAPI port (0 = any free port)."""
    rerun_port: int = 9877
    """Rerun web-viewer port (was 9090, rosbridge's default)."""
    rerun_grpc_port: int = 9876
    """Rerun gRPC data port (what the web viewer pulls from)."""
    record: bool = True
    """Record every session (MCAP + rrd) and serve the live Rerun viewer; ``--no-record``: neither."""
    recordings: pathlib.Path = pathlib.Path("recordings")
    """Folder of the recordings (one sub-folder per session); also what the GUI lists."""

    def video(self) -> VideoOptions:
        """The camera and tracker options."""
        return VideoOptions(
            camera=self.camera, tracker=self.tracker, points=self.points, appearance=self.appearance
        )

    engine: EngineConfig = dataclasses.field(
        default_factory=lambda: EngineConfig(control_hz=CONSOLE_CONTROL_HZ)
    )
    """Session engine: control and camera rates, tracking and feedback timeouts (its
    ``method`` is set from ``--method``). The console's loop runs at the camera's 25 Hz."""
    gui: GuiConfig = dataclasses.field(default_factory=GuiConfig)
    """GUI refresh rates and looks."""
    crtk: CrtkSessionConfig = dataclasses.field(default_factory=CrtkSessionConfig)
    """With ``--arm crtk``: namespace, transport (ros1 | rosbridge), URIs, joint map, camera
    topic (the same options as ``ddpmi run``)."""
    live: LiveStreamConfig = dataclasses.field(default_factory=LiveStreamConfig)
    """What the live Rerun viewer is sent (a thinned copy; the recording keeps every step)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.step_scale <= 5.0:
            raise ValueError(f"--step-scale must be in (0, 5], got {self.step_scale}")
