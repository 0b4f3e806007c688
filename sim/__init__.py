"""MuJoCo simulation of the paper's continuum manipulators, scenes and camera.

Public API::

    from sim import list_scenes, load_scene, SimWorld, SceneError, ROBOTS  # ("endowrist5", "cm3")
    world = SimWorld("free", robot="cm3", seed=0, render=True, realtime=False,
                     control_period_s=1 / 15, resolution=(320, 240))
    world.arm                      # app.interfaces.arm.Arm + Steppable (advance(dt) steps physics)
    world.camera                   # app.interfaces.camera.Camera (headless: resolution, read() -> None)
    world.markers                  # MarkerSpec per band (colour, HSV windows), feature-point order
    world.feature_indices(role)    # "tip" (1), "curvature" (3), "s_shape" (5, cm3)
    world.true_points()            # (M, 2) px where each band appears (visible-band centroid)
    world.axis_points()            # (M, 2) px projection of each band's axis point
    world.noisy_points(rng)        # true points + the scene's pixel noise
    world.contact(), world.contact_info()
    world.sample_target(rng), world.sample_radius(rng)
    world.oracle_jacobian(feature_fn)   # (N, n) FD-settle on a private copy of the physics
    world.home_position, world.geometry(), world.sim_time_s, world.reset(seed), world.close()

Importing :mod:`sim` chooses the OpenGL backend (``MUJOCO_GL``) before MuJoCo is imported, so
import ``sim`` before ``mujoco`` (or set ``MUJOCO_GL`` yourself). Scene schema:
``sim/scenes/README.md``; robot models and every constant: ``sim/models/README.md``.
"""

from __future__ import annotations

from sim._gl import GL_BACKEND as GL_BACKEND  # first: sets MUJOCO_GL before mujoco loads
from sim._reader import SceneError as SceneError
from sim.actuation import ActuationConfig as ActuationConfig
from sim.arm import SimArm as SimArm
from sim.arm import SimArmConfig as SimArmConfig
from sim.markers import MarkerSpec as MarkerSpec
from sim.robots import ROBOTS as ROBOTS
from sim.scene import Scene as Scene
from sim.scene_parse import list_scenes as list_scenes
from sim.scene_parse import load_scene as load_scene
from sim.sensing import ContactInfo as ContactInfo
from sim.sensing import GeomInfo as GeomInfo
from sim.targets import TargetError as TargetError
from sim.world import SimWorld as SimWorld
