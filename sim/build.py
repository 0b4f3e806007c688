"""Compose a MuJoCo model: robot file + floor, lights, camera and the scene's obstacles.

Rendering settings follow docs/design/simulator.md: shadows off, no MSAA, lights
without shadows, a floor and an explicit ``statistic`` extent so that the far clipping plane
does not fall in front of a millimetre-scale robot (the black-image pitfall).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from sim.appearance import Appearance, apply_appearance
from sim.mjcf_robot import model_path
from sim.obstacles import add_obstacle, body_name
from sim.scene import CameraSpec, SceneConfig

CAMERA_NAME = "scene_cam"
"""Name of the scene camera in the compiled model."""

MAX_RENDER = (640, 480)
"""Largest offscreen buffer allocated by default, px (the 640 x 480 option)."""


def look_at_quat(pos: np.ndarray, lookat: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Quaternion of a MuJoCo camera at ``pos`` looking at ``lookat`` (camera -z forward, +y up).

    Raises:
        ValueError: ``up`` is parallel to the viewing direction.
    """
    f = np.asarray(lookat, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    x = np.cross(f, up)
    if np.linalg.norm(x) < 1e-6:
        raise ValueError("camera 'up' is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    mat = np.column_stack([x, y, -f])  # columns: camera axes in world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.flatten())
    return quat


def perturb_camera(
    model: mujoco.MjModel,
    cam_id: int,
    nominal: tuple[np.ndarray, np.ndarray, float],
    cam: CameraSpec,
    rng: np.random.Generator,
) -> None:
    """Write a seeded random perturbation of the camera into ``model`` (no result may
    depend on one calibration): position + N(0, pos_sigma), rotation by a rotation vector
    drawn from N(0, rot_sigma) per axis, fovy + N(0, fovy_sigma).

    Args:
        model: Compiled scene (``cam_pos``, ``cam_quat``, ``cam_fovy`` are overwritten).
        cam_id: Camera id.
        nominal: ``(pos, quat, fovy_deg)`` of the unperturbed camera.
        cam: The scene's camera (the sigmas).
        rng: Generator drawn from.
    """
    pos, quat, fovy = nominal
    model.cam_pos[cam_id] = pos + rng.normal(0.0, cam.pos_sigma_m, 3)
    rotvec = rng.normal(0.0, np.radians(cam.rot_sigma_deg), 3)
    angle = float(np.linalg.norm(rotvec))
    axis = rotvec / angle if angle > 0 else np.array([1.0, 0.0, 0.0])
    dq, q = np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(dq, axis, angle)
    mujoco.mju_mulQuat(q, quat, dq)
    model.cam_quat[cam_id] = q
    model.cam_fovy[cam_id] = fovy + rng.normal(0.0, cam.fovy_sigma_deg)


def euler_quat(euler_deg: tuple[float, float, float]) -> np.ndarray:
    """Quaternion of extrinsic x-y-z Euler angles in degrees."""
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(np.asarray(euler_deg, float)), "XYZ")
    return quat


@dataclasses.dataclass(frozen=True)
class BuiltModel:
    """A compiled scene with the ids that the world needs."""

    model: mujoco.MjModel
    """The compiled model."""
    camera_id: int
    """Id of :data:`CAMERA_NAME`."""
    robot_geoms: np.ndarray
    """Ids of the robot's collision geoms."""
    obstacle_geoms: dict[str, np.ndarray]
    """Obstacle name -> its geom ids."""
    obstacle_bodies: dict[str, np.ndarray]
    """Obstacle name -> its body ids."""
    geom_owner: np.ndarray
    """Per geom: -2 robot collision geom, k >= 0 index of the obstacle (scene order), -1 other."""


def _add_camera(spec: mujoco.MjSpec, cam: CameraSpec) -> None:
    spec.worldbody.add_camera(
        name=CAMERA_NAME,
        pos=list(cam.pos),
        quat=list(look_at_quat(np.array(cam.pos), np.array(cam.lookat), np.array(cam.up))),
        fovy=cam.fovy_deg,
    )


def _add_environment(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    env = config.environment
    # floor: collides with the robot only (contype 0, conaffinity 1), so obstacles placed
    # near it are never disturbed by it
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3.0, 3.0, 0.01],
        pos=[0, 0, env.floor_z_m],
        rgba=list(env.floor_rgba),
        contype=0,
        conaffinity=1,
    )
    for i, (pos, diffuse) in enumerate((((0.0, 0.3, 0.5), 0.55), ((0.2, -0.3, 0.4), 0.25))):
        spec.worldbody.add_light(
            name=f"light{i}",
            pos=list(pos),
            dir=list(-np.asarray(pos) / np.linalg.norm(pos)),
            diffuse=[diffuse] * 3,
            specular=[0.1] * 3,
            castshadow=False,
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        )


def _visual(spec: mujoco.MjSpec, config: SceneConfig, resolution: tuple[int, int]) -> None:
    vis = spec.visual
    vis.quality.shadowsize = 0  # a 4096^2 shadow map costs ~100 ms per frame on llvmpipe
    vis.quality.offsamples = 0  # no MSAA: marker colours stay exact (docs/design/vision.md)
    vis.global_.offwidth = max(resolution[0], MAX_RENDER[0])
    vis.global_.offheight = max(resolution[1], MAX_RENDER[1])
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.35, 0.35, 0.35]
    vis.headlight.specular = [0.0, 0.0, 0.0]
    # far-plane pitfall: zfar = 50 x extent; the floor plane alone does not set the extent
    spec.stat.extent = 0.3
    spec.stat.center = list(config.camera.lookat)
    vis.map.znear = 0.002  # x extent = 0.6 mm: nothing in view is closer
    vis.map.zfar = 10.0  # x extent = 3 m


def build_model(
    config: SceneConfig,
    resolution: tuple[int, int] = (320, 240),
    appearance: Appearance = "markers",
) -> BuiltModel:
    """Compile the scene ``config`` (robot, environment, camera, obstacles).

    Args:
        config: Scene resolved for one robot.
        resolution: Largest render size that will be requested, ``(w, h)`` px.
        appearance: The instrument's look (:mod:`sim.appearance`); physics is the same.
    """
    spec = mujoco.MjSpec.from_file(str(model_path(config.robot)))
    apply_appearance(spec, appearance)
    spec.modelname = f"{config.robot}_scene"
    _visual(spec, config, resolution)
    _add_environment(spec, config)
    _add_camera(spec, config.camera)
    for obstacle in config.obstacles:
        add_obstacle(spec, obstacle)
    model = spec.compile()
    robot_body = model.body("shaft").id
    robot_geoms = [
        g
        for g in range(model.ngeom)
        if root_child(model, model.geom_bodyid[g]) == robot_body and model.geom_contype[g]
    ]
    obstacle_geoms, obstacle_bodies = {}, {}
    for obstacle in config.obstacles:
        prefix = body_name(obstacle.name)
        bodies = [
            b
            for b in range(model.nbody)
            if model.body(b).name == prefix or model.body(b).name.startswith(prefix + "__")
        ]
        obstacle_bodies[obstacle.name] = np.array(bodies, dtype=int)
        obstacle_geoms[obstacle.name] = np.array(
            [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies], dtype=int
        )
    owner = np.full(model.ngeom, -1, dtype=int)
    owner[robot_geoms] = -2
    for k, geoms in enumerate(obstacle_geoms.values()):
        owner[geoms] = k
    return BuiltModel(
        model=model,
        geom_owner=owner,
        camera_id=model.camera(CAMERA_NAME).id,
        robot_geoms=np.array(robot_geoms, dtype=int),
        obstacle_geoms=obstacle_geoms,
        obstacle_bodies=obstacle_bodies,
    )


def root_child(model: mujoco.MjModel, body: int) -> int:
    """The ancestor of ``body`` that is a direct child of the world."""
    while model.body_parentid[body] != 0:
        body = model.body_parentid[body]
    return body
