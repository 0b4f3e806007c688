"""The camera and tracker of a session: ``--camera``, ``--tracker``, ``--points``, ``--appearance``.

Defaults follow the source: the simulator's banded instrument goes through the colour-marker
tracker; every other source (a video, a USB or capture device, a stream, a ROS topic other
than ``ddpmi dvrk-sim``'s) through Lucas-Kanade on picked points. ``--tracker lk`` on the
simulator renders the bare metal instrument (no bands) unless ``--appearance`` says otherwise.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from app.backend.cameras.choice import CameraChoice, parse_camera
from app.backend.session.picked_points import PointsError, parse_points
from app.backend.tracking.lk import LucasKanadeConfig

TrackerName = Literal["markers", "lk"]

SESSION_LK = LucasKanadeConfig(win_px=21, fb_max_px=1.5, max_error=50.0)
"""LK in a session: a 21 px window and looser gates than the tracker's defaults keep the
EndoWrist's points through roll and bending (with 15 px and 0.5 px most were LOST within
100 frames of motion; see docs/cameras.md)."""

SIM_ROS_PREFIX = "/dvrk_sim/"
"""Topics of ``ddpmi dvrk-sim`` (the simulator's banded instrument)."""


@dataclasses.dataclass(frozen=True)
class VideoOptions:
    """Where frames come from and what follows the features in them."""

    camera: str = "auto"
    """``sim`` (the simulator's camera), ``ros[:<topic>]`` (a ROS image topic),
    ``opencv:<spec>`` (device index, device path, video file, RTSP/HTTP URL), or ``auto``:
    ``sim`` with ``--arm sim``, ``ros`` (the ``--crtk.camera-topic``) with ``--arm crtk``."""
    tracker: Literal["auto", "markers", "lk"] = "auto"
    """``markers`` (colour bands), ``lk`` (Lucas-Kanade on picked points) or ``auto``:
    markers on the simulator's banded instrument, LK on every other source."""
    points: str | None = None
    """LK feature points ``"u,v;u,v;..."`` px, base to tip (the last is the tip; 3 for
    curvature). None: the simulator's true points at start (simulated camera), else picked
    in the GUI."""
    appearance: Literal["auto", "markers", "metal"] = "auto"
    """Simulated instrument: ``markers`` (colour bands), ``metal`` (bare textured metal, for
    LK) or ``auto`` (metal with ``--tracker lk``, else markers)."""
    loop_video: bool = True
    """A video file starts again at its end (``--no-loop-video``: it ends, the loop holds)."""


@dataclasses.dataclass(frozen=True)
class ResolvedVideo:
    """:class:`VideoOptions` with every ``auto`` decided."""

    camera: CameraChoice
    """The parsed camera."""
    tracker: TrackerName
    """``markers`` or ``lk``."""
    points: tuple[tuple[float, float], ...] | None
    """Given LK points, px."""
    appearance: Literal["markers", "metal"]
    """The simulated instrument's look."""
    loop_video: bool
    """Loop a video file."""


def resolve(opts: VideoOptions, arm: str, default_topic: str = "") -> ResolvedVideo:
    """Decide every ``auto``; raises ValueError (naming the option) on bad values."""
    text = opts.camera if opts.camera != "auto" else ("sim" if arm == "sim" else "ros")
    choice = parse_camera(text)
    if choice.kind == "sim" and arm != "sim":
        raise ValueError(
            "--camera sim needs the simulator (--arm sim); use ros:<topic> or opencv:<spec>"
        )
    if choice.kind == "ros" and not choice.target:
        choice = CameraChoice("ros", default_topic)
    try:
        points = parse_points(opts.points) if opts.points else None
    except PointsError as exc:
        raise ValueError(str(exc)) from None
    tracker: TrackerName
    if opts.tracker != "auto":
        tracker = opts.tracker
    elif choice.kind == "sim":
        tracker = "lk" if opts.appearance == "metal" else "markers"
    elif choice.kind == "ros" and choice.target.startswith(SIM_ROS_PREFIX):
        tracker = "markers"
    else:
        tracker = "lk"
    if points is not None and tracker != "lk":
        raise ValueError("--points needs the LK tracker (--tracker lk)")
    appearance: Literal["markers", "metal"]
    if opts.appearance == "auto":
        appearance = "metal" if tracker == "lk" else "markers"
    else:
        appearance = opts.appearance
    return ResolvedVideo(choice, tracker, points, appearance, opts.loop_video)


def is_live(video: ResolvedVideo) -> bool:
    """True for a source with its own clock (a device, a stream, a ROS topic): a simulated
    arm must then run in real time too (lockstep would read it faster than it delivers)."""
    choice = video.camera
    if choice.kind == "ros":
        return True
    if choice.kind != "opencv":
        return False
    from app.backend.cameras.source import parse_source

    return parse_source(choice.target).kind != "file"


def open_camera(video: ResolvedVideo, *, realtime: bool, transport: Any = None) -> Any:
    """Open a ``ros`` or ``opencv`` camera (``sim`` is the world's own).

    ``realtime`` False plays a video file one frame per read (lockstep runs); live sources
    always deliver the newest frame.

    Raises:
        CameraError: the source cannot be opened (the message names it).
    """
    choice = video.camera
    if choice.kind == "opencv":
        from app.backend.cameras import OpenCVCamera, OpenCVCameraConfig

        return OpenCVCamera(
            OpenCVCameraConfig(
                source=choice.target,
                playback="realtime" if realtime else "fast",
                loop=video.loop_video,
            )
        )
    if choice.kind == "ros":
        from app.backend.crtk.ros_camera import RosImageCamera, RosImageCameraConfig

        return RosImageCamera(RosImageCameraConfig(topic=choice.target), transport=transport)
    raise ValueError(f"camera {choice.label!r} is not opened here")


def feature_source(
    video: ResolvedVideo,
    camera: Any,
    markers: tuple[Any, ...],
    *,
    initial: Any = None,
    roles: dict[str, tuple[int, ...]] | None = None,
) -> tuple[Any, tuple[str, ...], dict[str, tuple[int, ...]]]:
    """The feature source on ``camera``, its point names and roles.

    ``markers`` are the robot's band specs (the marker tracker's colours; the simulator's
    point names); ``initial`` seeds LK from the first frame when no points were given.
    """
    from app.backend.session.sources import TrackedSource

    names = tuple(m.name for m in markers)
    if video.tracker == "markers":
        from app.backend.tracking import MarkerTracker

        return TrackedSource(camera, MarkerTracker.from_specs(markers)), names, dict(roles or {})
    from app.backend.session.lk_source import LKSource

    source = LKSource(
        camera,
        video.points,
        initial=initial,
        config=SESSION_LK,
        label=video.camera.label,
        names=names if video.points is None else None,
        roles=roles if video.points is None else None,
    )
    if video.points is None and initial is not None:
        return source, names, dict(roles or {})
    return source, source.names, source.roles
