"""Scenes: every built-in compiles and steps for both robots without MuJoCo warnings; files
given by path work the same; malformed files name the file, the key and the expectation."""

from __future__ import annotations

import pathlib
import shutil

import numpy as np
import pytest

from sim import ROBOTS, SceneError, SimWorld, list_scenes, load_scene
from sim.scene import scene_path

from .conftest import random_walk, ready_world

BUILT_INS = [
    "air_cushion",
    "deformable_convex",
    "deformable_flat",
    "deformable_object",
    "free",
    "heart_phantom",
    "rigid_convex",
    "rigid_flat",
]


def test_exactly_the_issue_scenes():
    assert list_scenes() == BUILT_INS


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("scene", [*BUILT_INS, "deformable_object:clamped"])
def test_scene_steps_under_random_commands_without_warnings(scene, robot):
    world = ready_world(scene, robot, render=False, seed=3)
    random_walk(world, np.random.default_rng(7), steps=15)  # 1 s of random servo goals
    assert [w.number for w in world.data.warning] == [0] * len(world.data.warning)
    assert np.all(np.isfinite(world.data.qpos))
    assert np.all(np.isfinite(world.true_points()))
    assert world.arm.operating_state().ready, world.arm.drain_events()
    world.close()


def test_variants_change_the_boundary_condition():
    cant = load_scene("deformable_object")
    both = load_scene("deformable_object", variant="clamped")
    assert cant.variant == "cantilever" and set(cant.variants) == {"cantilever", "clamped"}
    for robot in ROBOTS:
        assert cant.config(robot).obstacles[0].boundary == "cantilever"
        assert both.config(robot).obstacles[0].boundary == "clamped"
    assert load_scene("deformable_object:clamped").name == "deformable_object:clamped"


def test_scene_by_path_equals_built_in(tmp_path):
    copy = tmp_path / "mine.toml"
    shutil.copy(scene_path("rigid_flat"), copy)
    a, b = load_scene("rigid_flat"), load_scene(copy)
    assert a.configs == b.configs


def test_user_scene_with_a_mesh_obstacle(tmp_path):
    (tmp_path / "tri.obj").write_text(
        "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    (tmp_path / "mesh.toml").write_text(
        """
robot = "endowrist5"
[camera]
lookat = [0.009, 0, -0.004]
distance_m = 0.042
elevation_deg = 30
[[obstacles]]
name = "wedge"
shape = "mesh"
mesh = "tri.obj"
pos = [0.008, -0.01, -0.03]
stiffness = { kind = "deformable", stiffness_n_per_m = 200, damping_ns_per_m = 2 }
"""
    )
    world = SimWorld(tmp_path / "mesh.toml", render=False)
    geoms = {g.name: g for g in world.geometry()}
    assert geoms["obs_wedge__geom"].type == "mesh" and geoms["obs_wedge__geom"].vertices.shape == (
        4,
        3,
    )
    world.close()


def _write(tmp_path: pathlib.Path, text: str) -> pathlib.Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


CAMERA = "[camera]\nlookat = [0.02, 0, 0]\ndistance_m = 0.07\n"


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("robot = 'cm3'\n", "camera", "a table"),
        (CAMERA + "[noise]\npixel_sigma = 0.3\n", "noise.pixel_sigma", "unknown key"),
        (CAMERA + "[noise]\nframe_drop_rate = 1.5\n", "noise.frame_drop_rate", "in [0, 0.95]"),
        (
            CAMERA + "[[obstacles]]\nname='p'\nshape='cube'\nsize=[1,1,1]\npos=[0,0,0]\n",
            "obstacles[0].shape",
            "one of",
        ),
        (
            CAMERA + "[[obstacles]]\nname='p'\nshape='box'\nsize=[0.01]\npos=[0,0,0]\n",
            "obstacles[0].size",
            "list of 3",
        ),
        (
            CAMERA + "[[obstacles]]\nname='p'\nshape='box'\nsize=[0.01,0.01,0.01]\npos=[0,0,0]\n"
            "stiffness = { kind = 'deformable' }\n",
            "obstacles[0].stiffness.stiffness_n_per_m",
            "required",
        ),
        (
            CAMERA + "[[obstacles]]\nname='m'\nshape='mesh'\nmesh='nope.stl'\npos=[0,0,0]\n",
            "obstacles[0].mesh",
            "existing",
        ),
        (CAMERA + "[features]\ntip = 'm9'\n", "features.tip", "marker names"),
        ("robot = 'cm4'\n" + CAMERA, "robot", "one of"),
        ("robot = 'cm3'\n[camera\n", "<syntax>", "valid TOML"),
    ],
)
def test_malformed_scene_names_file_key_and_expectation(tmp_path, text, key, expected):
    path = _write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.file == str(path) and err.key == key and expected in str(err)
    assert str(path) in str(err) and key in str(err)


def test_unknown_names_are_clear():
    with pytest.raises(ValueError, match="built-in scenes"):
        load_scene("moon")
    with pytest.raises(SceneError, match="variant"):
        load_scene("deformable_object:hanging")
    with pytest.raises(ValueError, match="unknown robot"):
        SimWorld("free", robot="cm4", render=False)
