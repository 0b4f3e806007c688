"""Robot models: generated files are current, designs follow the recipe, markers are distinct."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sim import ROBOTS, SimWorld
from sim.markers import HUE, HUE_HALF_WIDTH
from sim.mjcf_robot import default_frictionloss, model_path, robot_mjcf
from sim.robots import get_design


@pytest.mark.parametrize("robot", ROBOTS)
def test_model_file_is_generated_from_design(robot):
    expected = robot_mjcf(get_design(robot), default_frictionloss(robot))
    assert model_path(robot).read_text() == expected, "run `python -m sim.mjcf_robot`"


@pytest.mark.parametrize("robot", ROBOTS)
def test_design_matches_paper_and_recipe(robot):
    world = SimWorld("free", robot=robot, render=False)
    d, m = world.design, world.model
    robot_hinges = [j for j in range(m.njnt) if m.joint(j).name.startswith(("pitch", "yaw"))]
    assert len(robot_hinges) == d.n_links * d.planes
    # k = N EI / L on every hinge
    assert np.allclose(
        m.jnt_stiffness[robot_hinges], d.n_links * d.bending_ei_nm2 / d.flex_length_m
    )
    # the straight tendon path equals the flexible length (sites at link centres)
    assert np.allclose(world.drive.rest, d.flex_length_m, rtol=1e-6)
    paper = {"cm3": (0.040, 0.00165), "endowrist5": (0.014, 0.0025)}[robot]
    assert (d.flex_length_m, d.radius_m) == paper
    assert len(world.markers) >= (5 if robot == "cm3" else 4)
    world.close()


def test_marker_hue_windows_never_overlap():
    for a, b in itertools.combinations(HUE.values(), 2):
        gap = min(abs(a - b), 180 - abs(a - b))
        assert gap > 2 * HUE_HALF_WIDTH


@pytest.mark.parametrize("robot", ROBOTS)
def test_feature_roles(robot):
    world = SimWorld("free", robot=robot, render=False)
    tip = world.feature_indices("tip")
    assert len(tip) == 1 and world.markers[tip[0]].role == "tip"
    assert len(set(world.feature_indices("curvature"))) == 3
    if robot == "cm3":
        assert len(set(world.feature_indices("s_shape"))) == 5
    else:
        with pytest.raises(ValueError, match="no s_shape"):
            world.feature_indices("s_shape")
    with pytest.raises(ValueError, match="unknown feature role"):
        world.feature_indices("elbow")
    world.close()
