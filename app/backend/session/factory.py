"""Build the parts of a session: the MuJoCo simulator (default) or a CRTK arm.

The engine never imports MuJoCo or ROS itself; it receives :class:`SessionParts` from
here, and a factory (robot, scene, seed) -> parts for ``ChooseSession``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from app.backend.engine.parts import PartsFactory, SessionParts
from app.backend.session.scenes import scene_text
from app.backend.session.sources import TruthSource
from app.backend.session.video import (
    ResolvedVideo,
    VideoOptions,
    feature_source,
    is_live,
    open_camera,
    resolve,
)


@dataclasses.dataclass(frozen=True)
class SimOptions:
    """How the simulated session is run."""

    render: bool = True
    """Close the loop through the rendered camera and the marker tracker (False: ground truth)."""
    realtime: bool = False
    """Physics in its own thread at wall-clock speed (the console); False: lockstep."""
    control_hz: float = 15.0
    """Control rate, Hz (one lockstep advance is one control period)."""
    resolution: tuple[int, int] = (320, 240)
    """Camera image (width, height), px."""
    feedback: Literal["camera", "em", "fbg"] = "camera"
    """Feature source: the camera (rendered and tracked, or ground truth), or a simulated 3-D
    sensor in its own frame, mm: ``em`` (EM tracker coils) or ``fbg`` (shape-sensing fibre);
    see :mod:`sim.sensors`."""
    sensor_noise_mm: float | None = None
    """3-D sensor noise override, mm: the EM tracker's per-axis σ or the FBG's σ at the tip
    (None: the defaults of :mod:`sim.sensors`)."""
    video: VideoOptions = dataclasses.field(default_factory=VideoOptions)
    """Camera source, tracker, LK points and the instrument's look."""


def sim_parts(robot: str, scene: str, seed: int, options: SimOptions | None = None) -> SessionParts:
    """A simulated session: :class:`sim.SimWorld` with its camera and a marker tracker.

    Raises:
        sim.SceneError: for a malformed or unknown scene.
        ValueError: for an unknown robot.
    """
    from sim import SimWorld, load_scene

    opts = options or SimOptions()
    video = resolve(opts.video, "sim")
    if opts.render and opts.feedback == "camera" and is_live(video) and not opts.realtime:
        opts = dataclasses.replace(opts, realtime=True)  # the camera has its own clock
    spec = load_scene(scene)
    world = SimWorld(
        spec,
        robot=robot,
        seed=seed,
        render=opts.render or opts.realtime,
        realtime=opts.realtime,
        control_period_s=1.0 / opts.control_hz,
        resolution=opts.resolution,
        appearance=video.appearance,
    )
    if opts.feedback == "camera":
        _follow_surface(world, video)
    names = tuple(m.name for m in world.markers)
    resolution = tuple(world.resolution)
    camera_label = video.camera.label
    closers: tuple = ()
    if opts.feedback != "camera":
        source, names, roles = _sensor_source(world, opts, seed)
        camera_label = opts.feedback
    elif opts.render:
        try:
            source, names, roles, resolution, closers = _camera_source(world, video, opts)
        except BaseException:
            world.close()
            raise
    else:
        source = TruthSource(world, np.random.default_rng([seed, 7]))
        roles = _camera_roles(world)
        camera_label = "sim (ground truth)"
    return SessionParts(
        robot=robot,
        scene=scene,
        seed=seed,
        arm=world.arm,
        source=source,
        marker_names=names,
        roles=roles,
        resolution=resolution,  # type: ignore[arg-type]
        arm_kind="sim",
        camera=camera_label,
        tracker=video.tracker if opts.feedback == "camera" and opts.render else "none",
        extra_close=closers,
        world=world,
        scene_text=scene_text(scene),
        lockstep=not opts.realtime,
    )


def _follow_surface(world, video: ResolvedVideo) -> None:
    """With LK on the simulator's camera, the world's true points become the surface LK
    follows (:meth:`sim.SimWorld.track_surface`), so that ``--target random``, the oracle and
    the recorded truth all mean the tracked points, not the band centroids. Also without
    rendering: the oracle run that checks such a target uses the same definition."""
    if video.tracker != "lk" or video.camera.kind != "sim":
        return
    pixels = world.true_points() if video.points is None else np.asarray(video.points, float)
    if len(pixels) == len(world.markers):  # other picks have no band to stand in for
        world.track_surface(pixels)


def _camera_source(world, video: ResolvedVideo, opts: SimOptions):
    """The simulated arm seen by the simulator's camera or by another source."""
    roles = _camera_roles(world)
    if video.camera.kind == "sim":
        camera = world.camera
        resolution = tuple(world.resolution)
        transport = None
    else:
        transport = None
        if video.camera.kind == "ros":
            from app.backend.crtk.config import CrtkConfig

            transport = CrtkConfig().open_transport()
        try:
            camera = open_camera(video, realtime=opts.realtime, transport=transport)
        except BaseException:
            if transport is not None:
                transport.close()
            raise
        resolution = tuple(camera.resolution)
    initial = (lambda _frame: world.true_points()) if video.camera.kind == "sim" else None
    markers = tuple(world.markers)
    source, names, roles = feature_source(video, camera, markers, initial=initial, roles=roles)
    if video.camera.kind != "sim" and video.tracker == "lk":
        names, roles = source.names, source.roles
    return source, names, roles, resolution, (() if transport is None else (transport.close,))


def _camera_roles(world) -> dict[str, tuple[int, ...]]:
    """Marker roles: tip, curvature, mixed (tip then curvature) and s_shape where it exists."""
    roles = {role: tuple(world.feature_indices(role)) for role in ("tip", "curvature")}
    roles["mixed"] = roles["tip"] + roles["curvature"]
    if world.design.s_shape:
        roles["s_shape"] = tuple(world.feature_indices("s_shape"))
    return roles


def _sensor_source(world, opts: SimOptions, seed: int):
    """A 3-D sensor source, its point names, and roles (the tip is the last point)."""
    from app.backend.session.sensor_source import SensorSource
    from sim.sensors import EMConfig, FBGConfig, make_sensor

    noise = opts.sensor_noise_mm
    config = None
    if noise is not None:
        config = (
            EMConfig(sigma_mm=noise) if opts.feedback == "em" else FBGConfig(sigma_tip_mm=noise)
        )
    sensor = make_sensor(world, opts.feedback, seed, config)
    source = SensorSource(sensor, world, with_frames=opts.render)
    m = len(source.names)
    return source, source.names, {"tip": (m - 1,), "all": tuple(range(m))}


def sim_factory(options: SimOptions | None = None) -> PartsFactory:
    """A (robot, scene, seed) -> parts factory for the simulator."""

    def build(robot: str, scene: str, seed: int, *, tracker: str | None = None) -> SessionParts:
        return sim_parts(robot, scene, seed, with_tracker(options or SimOptions(), tracker))

    return build


def with_tracker(opts: SimOptions, tracker: str | None) -> SimOptions:
    """``opts`` with another tracker (``None``: as they are); the instrument's look and the
    LK points follow it."""
    if tracker is None or tracker == opts.video.tracker:
        return opts
    video = dataclasses.replace(
        opts.video,
        tracker=tracker,  # type: ignore[arg-type]
        appearance="auto",
        points=opts.video.points if tracker == "lk" else None,
    )
    return dataclasses.replace(opts, video=video)


def build_parts(
    arm: Literal["sim", "crtk"],
    robot: str,
    scene: str,
    seed: int,
    *,
    render: bool = True,
    realtime: bool = False,
    control_hz: float = 15.0,
    crtk_config: object | None = None,
    feedback: Literal["camera", "em", "fbg"] = "camera",
    sensor_noise_mm: float | None = None,
    video: VideoOptions | None = None,
) -> tuple[SessionParts, PartsFactory]:
    """Parts and a rebuild factory for ``--arm sim`` or ``--arm crtk``.

    Raises:
        ValueError: an unknown arm, or 3-D sensor feedback with a CRTK arm (simulated only).
    """
    if arm == "sim":
        opts = SimOptions(
            render=render,
            realtime=realtime,
            control_hz=control_hz,
            feedback=feedback,
            sensor_noise_mm=sensor_noise_mm,
            video=video or VideoOptions(),
        )
        factory = sim_factory(opts)
        return factory(robot, scene, seed), factory
    if arm == "crtk":
        if feedback != "camera":
            raise ValueError(f"--feedback {feedback} is simulated only (use --arm sim)")
        from app.backend.crtk.session import crtk_factory

        factory = crtk_factory(crtk_config, render=render, control_hz=control_hz, video=video)
        return factory(robot, scene, seed), factory
    raise ValueError(f"arm must be 'sim' or 'crtk', got {arm!r}")
