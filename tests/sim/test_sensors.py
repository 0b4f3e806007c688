"""Simulated 3-D sensors (EM tracker, FBG fibre) and the reachable-goal samplers beyond the
tip target, on the real MuJoCo robots."""

from __future__ import annotations

import numpy as np
import pytest

import sim  # noqa: F401  (before anything imports mujoco)
from app.control.shape_features import KPX, SShape
from sim import SimWorld
from sim.reachable import (
    interior_tip,
    sample_mixed,
    sample_pose,
    sample_s_shape,
    sample_sensor_point,
)
from sim.sensors import EMConfig, FBGConfig, FBGShapeSensor, make_sensor, random_frame


@pytest.fixture(scope="module")
def worlds():
    made = {r: SimWorld("free", robot=r, seed=3, render=False) for r in ("cm3", "endowrist5")}
    yield made
    for w in made.values():
        w.close()


def test_sensor_frames_are_seeded_rigid_transforms():
    a = random_frame(np.random.default_rng(5))
    b = random_frame(np.random.default_rng(5))
    c = random_frame(np.random.default_rng(6))
    np.testing.assert_array_equal(a.R, b.R)
    assert not np.allclose(a.R, c.R)
    for f in (a, c):
        np.testing.assert_allclose(f.R @ f.R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(f.R) == pytest.approx(1.0)
        assert np.all(np.abs(f.t_mm) <= 200.0)
    p = np.array([[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]])  # m
    q = a.apply(p)  # mm
    assert np.linalg.norm(q[0] - q[1]) == pytest.approx(1000 * np.linalg.norm(p[0] - p[1]))


@pytest.mark.parametrize("robot", ["cm3", "endowrist5"])
def test_em_tracker_reads_its_coils_in_its_own_frame_with_jitter(worlds, robot):
    world = worlds[robot]
    em = make_sensor(world, "em", seed=1, config=EMConfig(points=("m1", "tip"), sigma_mm=0.2))
    truth = em.true_positions()
    names = [m.name for m in world.markers]
    world_mm = 1000 * world.marker_positions()[[names.index("m1"), names.index("tip")]]
    np.testing.assert_allclose(truth, em.frame.apply(world_mm / 1000), atol=1e-9)
    # not the world frame: the controller cannot know it
    assert np.linalg.norm(truth - world_mm) > 1.0
    # distances survive (rigid), in mm
    assert np.linalg.norm(truth[1] - truth[0]) == pytest.approx(
        np.linalg.norm(world_mm[1] - world_mm[0])
    )
    reads = np.stack([em.read() for _ in range(600)])
    np.testing.assert_allclose(reads.mean(axis=0), truth, atol=0.05)
    assert reads.std(axis=0).mean() == pytest.approx(0.2, rel=0.1)
    assert em.names == ("em_m1", "em_tip")


@pytest.mark.parametrize("robot", ["cm3", "endowrist5"])
def test_fbg_stations_lie_along_the_backbone_with_error_growing_to_the_tip(worlds, robot):
    world = worlds[robot]
    fbg = make_sensor(world, "fbg", seed=1, config=FBGConfig(stations=8, sigma_tip_mm=0.3))
    assert isinstance(fbg, FBGShapeSensor)
    truth = fbg.true_positions()
    assert truth.shape == (8, 3)
    tip_site = 1000 * world.data.site_xpos[world.model.site("tip").id]
    np.testing.assert_allclose(truth[-1], fbg.frame.apply(tip_site[None] / 1000)[0], atol=1e-9)
    # equal arc-length stations: equal chords (to the bend), summing to about the length
    chords = np.linalg.norm(np.diff(truth, axis=0), axis=1)
    length_mm = 1000 * world.design.flex_length_m
    assert chords.max() - chords.min() < 0.05 * chords.mean()
    assert 0.8 * length_mm < chords.sum() * 8 / 7 <= 1.01 * length_mm
    reads = np.stack([fbg.read() for _ in range(400)])
    spread = reads.std(axis=0).mean(axis=1)
    assert spread[0] < spread[3] < spread[-1]
    assert spread[-1] == pytest.approx(0.3, rel=0.15)


def test_sensor_configuration_errors_are_clear(worlds):
    world = worlds["endowrist5"]
    with pytest.raises(ValueError, match="no marker"):
        make_sensor(world, "em", 0, EMConfig(points=("m4",)))  # the EndoWrist has m1..m3, tip
    with pytest.raises(ValueError, match="sigma"):
        make_sensor(world, "em", 0, EMConfig(sigma_mm=-1.0))
    with pytest.raises(ValueError, match="stations"):
        make_sensor(world, "fbg", 0, FBGConfig(stations=0))
    with pytest.raises(ValueError, match="'em' or 'fbg'"):
        make_sensor(world, "camera", 0)


def test_reachable_samplers_read_the_goal_off_a_settled_pose(worlds):
    world = worlds["cm3"]
    rng = np.random.default_rng(4)
    r1, r2 = sample_s_shape(world, np.random.default_rng(4))
    pose = sample_pose(world, rng)  # the same draw as the sampler above
    g = SShape()(pose.points_px[list(world.feature_indices("s_shape"))]).gamma
    np.testing.assert_allclose([KPX / r1, KPX / r2], g, rtol=1e-9)
    u, v, radius = sample_mixed(world, np.random.default_rng(4))
    tip = world.feature_indices("tip")[0]
    np.testing.assert_allclose([u, v], pose.points_px[tip])
    assert 5.0 < radius
    em = make_sensor(world, "em", seed=2)
    p = sample_sensor_point(world, em, np.random.default_rng(4))
    np.testing.assert_allclose(p, em.true_positions(pose.rollout.data)[-1])
    # the live world did not move
    np.testing.assert_allclose(world.arm.measured_js().position, world.home_position, atol=1e-6)
    with pytest.raises(ValueError, match="s_shape"):
        sample_s_shape(worlds["endowrist5"], rng)


@pytest.mark.parametrize("robot", ["cm3", "endowrist5"])
def test_interior_tip_is_bent_further_than_home(worlds, robot):
    world = worlds[robot]
    u, v = interior_tip(world)
    home = world.true_points()[world.feature_indices("tip")[0]]
    assert np.all(np.isfinite([u, v])) and np.linalg.norm(np.array([u, v]) - home) > 5.0
