"""Session parts on a CRTK arm: ``ddpmi run --arm crtk`` and ``ddpmi console --arm crtk``.

The arm is a :class:`CrtkArm`; features come from the ROS camera through the colour-marker
tracker (``render=True``), or from the simulator's ground-truth topic (``render=False``; only
``ddpmi dvrk-sim`` publishes it). The robot's marker colours and the scene's feature roles are
read from the same robot design and scene file the simulator uses, so the client and
``ddpmi dvrk-sim --robot R --scene S`` agree on what the points are.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from app.backend.crtk.config import CrtkConfig
from app.backend.crtk.crtk_arm import CrtkArm
from app.backend.crtk.simulated.feature_topic import TRUTH_TOPIC, TopicTruthSource
from app.backend.engine.parts import PartsFactory, SessionParts

#: The joint map each robot uses by default.
ROBOT_JOINT_MAPS = {"endowrist5": "snake5mm", "cm3": "cm3_discs"}


@dataclasses.dataclass(frozen=True)
class CrtkSessionConfig:
    """How a session reaches its arm, camera and (simulator only) ground truth."""

    arm: CrtkConfig = dataclasses.field(default_factory=CrtkConfig)
    """The CRTK bridge (namespace, transport, safety)."""
    joint_map: str | None = None
    """Joint map; None picks the robot's (endowrist5 -> snake5mm, cm3 -> cm3_discs)."""
    camera_topic: str = "/dvrk_sim/camera/image_raw/compressed"
    """Image topic of the camera that sees the robot (the ECM's, or dvrk-sim's)."""
    truth_topic: str = TRUTH_TOPIC
    """Ground-truth feature topic used when not rendering (published by dvrk-sim only)."""


def _design(
    robot: str, scene: str
) -> tuple[tuple[Any, ...], dict[str, tuple[int, ...]], tuple[int, int], str | None]:
    """Marker specs, feature roles, image size and scene text of ``robot`` in ``scene``."""
    from app.backend.session.scenes import scene_text
    from sim import sensing
    from sim.robots import get_design
    from sim.scene_parse import load_scene

    markers = tuple(get_design(robot).markers)
    config = load_scene(scene).config(robot)
    roles = {
        r: tuple(sensing.feature_indices(markers, config.features, r, robot))
        for r in ("tip", "curvature")
    }
    return markers, roles, tuple(config.camera.resolution), scene_text(scene)  # type: ignore[return-value]


def crtk_parts(
    robot: str,
    scene: str,
    seed: int,
    config: CrtkSessionConfig | None = None,
    *,
    render: bool = True,
    video: Any = None,
) -> SessionParts:
    """Connect to the arm (and camera) and return the session's parts.

    Raises:
        ArmFault: the arm does not answer or its joints do not match the joint map.
        RosUnavailable: no master / rosbridge server.
        RuntimeError: no image on the camera topic.
    """
    cfg = config or CrtkSessionConfig()
    arm_cfg = cfg.arm
    joint_map = cfg.joint_map or ROBOT_JOINT_MAPS.get(robot)
    if joint_map is not None:
        arm_cfg = dataclasses.replace(arm_cfg, joint_map=joint_map)
    from app.backend.session.video import VideoOptions, feature_source, open_camera, resolve

    resolved = resolve(video or VideoOptions(), "crtk", cfg.camera_topic)
    markers, roles, resolution, text = _design(robot, scene)
    names = tuple(m.name for m in markers)
    transport = arm_cfg.open_transport(arm_cfg.connect_timeout_s)
    try:
        arm = CrtkArm(arm_cfg, transport=transport)
        if render:
            camera = open_camera(resolved, realtime=True, transport=transport)
            resolution = camera.resolution
            source: Any
            source, names, roles = feature_source(resolved, camera, markers, roles=roles)
        else:
            source = TopicTruthSource(transport, cfg.truth_topic)
    except BaseException:
        transport.close()
        raise
    return SessionParts(
        robot=robot,
        scene=scene,
        seed=seed,
        arm=arm,
        source=source,
        marker_names=names,
        roles=roles,
        resolution=resolution,
        arm_kind="crtk",
        arm_namespace=arm_cfg.arm,
        world=None,
        scene_text=text,
        lockstep=False,
        camera=resolved.camera.label if render else "ros (ground truth)",
        tracker=resolved.tracker if render else "none",
        extra_close=(transport.close,),
    )


def crtk_factory(
    config: object | None = None,
    *,
    render: bool = True,
    control_hz: float = 15.0,
    video: Any = None,
) -> PartsFactory:
    """A (robot, scene, seed) -> parts factory on a CRTK arm (``control_hz`` is the engine's)."""
    if config is not None and not isinstance(config, CrtkSessionConfig | CrtkConfig):
        raise TypeError(
            f"crtk_config must be a CrtkSessionConfig or CrtkConfig, got {type(config).__name__}"
        )
    cfg = CrtkSessionConfig(arm=config) if isinstance(config, CrtkConfig) else config
    del control_hz  # the engine paces itself; the bridge streams whatever it is sent

    def build(robot: str, scene: str, seed: int, *, tracker: str | None = None) -> SessionParts:
        chosen = video
        if tracker is not None:
            from app.backend.session.video import VideoOptions

            base = video or VideoOptions()
            points = base.points if tracker == "lk" else None
            chosen = dataclasses.replace(base, tracker=tracker, points=points)
        return crtk_parts(robot, scene, seed, cfg, render=render, video=chosen)

    return build
