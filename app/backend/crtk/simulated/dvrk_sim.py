"""``ddpmi dvrk-sim``: a simulated dVRK PSM on ROS 1, backed by the MuJoCo robot.

Serves the ROS interface of a dVRK 2.4 PSM (:mod:`.psm_node`) for ``sim.SimWorld``'s arm in real
time, its rendered camera as ``<camera-topic>`` (Image) and ``<camera-topic>/compressed``
(JPEG), the ground-truth feature pixels on ``--truth-topic``, and optionally a rosbridge v2
server so that rosbridge clients (``--transport rosbridge``) reach it too. ``--physics
kinematic`` swaps MuJoCo for a first-order joint tracker (no camera): transport tests and
benchmarks. Needs a ROS master; prints how to start one when none answers (``--start-master``
runs one in this process instead).
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import threading
import time
from typing import Literal

import numpy as np

from app.backend.crtk._rospy import RosUnavailable, master_reachable, master_uri, require_master
from app.interfaces.robots import RobotName


@dataclasses.dataclass(frozen=True)
class DvrkSimArgs:
    """A simulated dVRK PSM speaking CRTK over ROS 1."""

    robot: RobotName = "endowrist5"
    """Robot on the PSM (the joint map follows unless --joint-map is given)."""
    scene: str = "free"
    """Built-in scene name or path to a scene file."""
    seed: int = 0
    """Seed of the scene's camera perturbation and noise."""
    physics: Literal["mujoco", "kinematic"] = "mujoco"
    """``mujoco``: the MuJoCo robot and camera; ``kinematic``: joints only, no camera."""
    arm: str = "PSM1"
    """Arm namespace."""
    joint_map: str | None = None
    """Joint map; None: snake5mm for endowrist5, cm3_discs for cm3."""
    joint_names: Literal["plain", "outer"] = "plain"
    """Publish dVRK 2.3+ joint names or the ``outer_*`` names of dVRK 2.0-2.2."""
    rate_hz: float = 100.0
    """measured_js / setpoint_js rate, Hz."""
    camera_topic: str = "/dvrk_sim/camera/image_raw"
    """Raw image topic; JPEG on ``<topic>/compressed``."""
    camera_hz: float = 25.0
    """Camera rate, Hz."""
    resolution: tuple[int, int] | None = None
    """Camera (width, height), px; None: the scene's."""
    truth_topic: str = "/dvrk_sim/feature_points"
    """Ground-truth feature pixels (PolygonStamped); empty to disable."""
    rosbridge_port: int = -1
    """Also serve rosbridge v2 on this port (9090 is rosbridge's); -1: off, 0: any free port."""
    rosbridge_host: str = "127.0.0.1"
    """Interface of the rosbridge server (it has no authentication: keep loopback)."""
    ros_master_uri: str | None = None
    """ROS 1 master; None uses $ROS_MASTER_URI or http://127.0.0.1:11311."""
    start_master: bool = False
    """Run a ROS master in this process: on the --ros-master-uri port; without it on
    $ROS_MASTER_URI's or 11311 when free, else on a free port (printed with its export line)."""
    duration_s: float = 0.0
    """Stop after this long, s (0: until Ctrl-C / SIGTERM)."""
    appearance: Literal["markers", "metal"] = "markers"
    """The instrument's look: colour ``markers`` or bare ``metal`` (for ``--tracker lk``)."""


def _arm_and_camera(args: DvrkSimArgs, jm):  # noqa: ANN001, ANN202 - returns (arm, camera, world)
    if args.physics == "kinematic":
        from app.backend.crtk.simulated.kinematic_arm import KinematicArm, KinematicArmConfig

        return KinematicArm(KinematicArmConfig.from_joint_map(jm)), None, None
    from sim import SimWorld, load_scene

    world = SimWorld(
        load_scene(args.scene),
        robot=args.robot,
        seed=args.seed,
        render=True,
        realtime=True,
        resolution=args.resolution,
        appearance=args.appearance,
    )
    return world.arm, world.camera, world


def _truth_loop(world, topic: str, rate_hz: float, seed: int, stop: threading.Event) -> None:  # noqa: ANN001
    """Publish the world's noisy true marker pixels at ``rate_hz``."""
    from app.backend.crtk.msgconv import stamp_to_dict
    from app.backend.crtk.simulated.feature_topic import POLYGON_STAMPED, points_message
    from app.backend.crtk.transport_ros1 import Ros1Transport

    pub = Ros1Transport().advertise(topic, POLYGON_STAMPED)
    rng = np.random.default_rng([seed, 7])
    while not stop.wait(1.0 / rate_hz):
        pts = world.noisy_points(rng)
        pub.publish(points_message(pts, tuple(world.resolution), stamp_to_dict(time.time())))
    pub.close()


def _port_free(port: int, host: str = "127.0.0.1") -> bool:
    """True when nothing listens on ``host:port``."""
    import socket

    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def run(args: DvrkSimArgs) -> int:
    """Serve until stopped; returns the exit code."""
    from app.backend.crtk.jointmap import load_joint_map
    from app.backend.crtk.session import ROBOT_JOINT_MAPS

    master = None
    uri = master_uri(args.ros_master_uri)
    standard = master_uri(None)  # what clients use without a setting (before a master sets it)
    if args.start_master:
        import urllib.parse

        from app.backend.crtk.simulated.master import LocalMaster, free_port

        # the standard URI ($ROS_MASTER_URI or :11311) when free, so that clients need no
        # setting; a free port when another master holds it (said below, with the export line)
        port = urllib.parse.urlparse(uri).port or 11311
        if not args.ros_master_uri and (master_reachable(uri) or not _port_free(port)):
            port = free_port()
        master = LocalMaster(port).start()
        uri = master.uri
    require_master(uri)
    jm = load_joint_map(args.joint_map or ROBOT_JOINT_MAPS[args.robot])
    arm, camera, world = _arm_and_camera(args, jm)
    from app.backend.crtk.simulated.psm_node import PsmNode, PsmNodeConfig

    closers = []
    stop = threading.Event()
    try:
        node = PsmNode(
            arm,
            PsmNodeConfig(arm=args.arm, joint_names=args.joint_names, rate_hz=args.rate_hz),
            joint_map=jm,
            master=uri,
        )
        closers.append(node.close)
        lines = [f"dvrk-sim: {args.arm} ({args.robot}, {args.physics}, {jm.source}) on {uri}"]
        if uri != standard:
            lines.append(f"dvrk-sim: clients: export ROS_MASTER_URI={uri}")
        if camera is not None:
            from app.backend.crtk.simulated.image_publisher import (
                ImagePublisher,
                ImagePublisherConfig,
            )

            images = ImagePublisher(
                camera, ImagePublisherConfig(topic=args.camera_topic, rate_hz=args.camera_hz)
            )
            closers.append(images.close)
            lines.append(f"dvrk-sim: camera {args.camera_topic} and {args.camera_topic}/compressed")
        if world is not None and args.truth_topic:
            t = threading.Thread(
                target=_truth_loop,
                args=(world, args.truth_topic, args.camera_hz, args.seed, stop),
                daemon=True,
            )
            t.start()
            closers.append(lambda: t.join(timeout=2.0))
            lines.append(f"dvrk-sim: ground-truth features {args.truth_topic}")
        if args.rosbridge_port >= 0:
            from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer

            bridge = RosbridgeServer(args.rosbridge_host, args.rosbridge_port, master=uri).start()
            closers.append(bridge.close)
            lines.append(f"dvrk-sim: rosbridge {bridge.url}")
        print("\n".join([*lines, "dvrk-sim: ready"]), flush=True)
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        try:
            stop.wait(args.duration_s if args.duration_s > 0 else None)
        except KeyboardInterrupt:
            pass
    finally:
        stop.set()
        for close in reversed(closers):
            close()
        (world.close if world is not None else arm.close)()
        if master is not None:
            master.stop()
    return 0


def main(argv: list[str]) -> int:
    """``ddpmi dvrk-sim [options]`` (see ``--help``)."""
    from app.backend.cli.args import parse

    args = parse(DvrkSimArgs, argv, "ddpmi dvrk-sim")
    try:
        return run(args)
    except RosUnavailable as exc:
        print(f"dvrk-sim: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"dvrk-sim: {exc}", file=sys.stderr)
        return 2
