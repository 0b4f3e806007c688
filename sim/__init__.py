"""MuJoCo simulation of the paper's continuum manipulators, scenes and camera.

Public API::

    from sim import list_scenes, load_scene, SimWorld, SceneError, ROBOTS
    world = SimWorld("free", robot="cm3", seed=0)

Importing :mod:`sim` chooses the OpenGL backend (``MUJOCO_GL``) before MuJoCo is imported, so
import ``sim`` before ``mujoco`` (or set ``MUJOCO_GL`` yourself).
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
