"""Obstacles: deformable ones deflect at their configured stiffness (robot pushing, within
20 %), the air cushion stiffens past its depth, contact truth and geometry are reported."""

from __future__ import annotations

import numpy as np
import pytest

from sim import SimWorld

from .conftest import ready_world


def push_series(world, obstacle: str, pitches) -> np.ndarray:
    """Pitch the EndoWrist down onto ``obstacle``; rows (normal force N, obstacle drop m)."""
    arm = world.arm
    body = world.built.obstacle_bodies[obstacle][0]
    z0 = world.data.xpos[body, 2]
    rows = []
    for p in pitches:
        assert arm.move_jp(np.array([p, 0.0, 0.0])).wait(20.0)
        arm.advance(1.0)
        info = world.contact_info()[obstacle]
        rows.append((info.force_n, z0 - world.data.xpos[body, 2]))
    return np.array(rows)


@pytest.mark.parametrize(
    ("scene", "obstacle", "k"),
    [("deformable_flat", "slab", 300.0), ("deformable_convex", "ball", 300.0)],
)
def test_deformable_obstacle_deflects_at_its_stiffness(scene, obstacle, k):
    world = ready_world(scene, "endowrist5", render=False)
    rows = push_series(world, obstacle, [0.9, 1.05, 1.2, 1.3])
    pushing = rows[rows[:, 0] > 0.05]
    assert len(pushing) >= 3, rows  # the robot really pushes
    slope = np.polyfit(pushing[:, 1], pushing[:, 0], 1)[0]  # N per m of obstacle travel
    assert slope == pytest.approx(k, rel=0.2), rows
    assert world.contact()
    world.close()


def test_air_cushion_is_soft_then_stiff_past_its_depth():
    world = SimWorld("air_cushion", robot="cm3", render=False)
    spec = world.config.obstacles[0].stiffness
    body = world.built.obstacle_bodies["cushion"][0]
    z0 = world.data.xpos[body, 2]
    forces = np.array([0.02, 0.06, 0.10, 0.4, 0.8, 1.2])  # N, pressing down
    drops = []
    for f in forces:
        world.data.xfrc_applied[body, 2] = -f
        world.arm.advance(1.0)
        drops.append(z0 - world.data.xpos[body, 2])
    drops = np.array(drops)
    soft = np.polyfit(drops[:3], forces[:3], 1)[0]
    stiff = np.polyfit(drops[3:], forces[3:], 1)[0]
    assert drops[2] < spec.depth_m < drops[3]
    assert soft == pytest.approx(spec.stiffness_n_per_m, rel=0.2)
    assert stiff == pytest.approx(spec.stiffness_n_per_m + spec.stiff_stiffness_n_per_m, rel=0.2)
    world.close()


def test_rod_boundary_conditions_differ_in_stiffness():
    k = {}
    for variant in ("cantilever", "clamped"):
        world = SimWorld(f"deformable_object:{variant}", robot="cm3", render=False)
        mid = world.built.obstacle_bodies["cord"][4]  # segment at mid-span
        z0 = world.data.xpos[mid, 2]
        world.data.xfrc_applied[mid, 2] = -0.02
        world.arm.advance(1.5)
        k[variant] = 0.02 / (z0 - world.data.xpos[mid, 2])
        world.close()
    # same cord: clamping the free end too makes mid-span far stiffer (theory 640 vs 80 N/m)
    assert k["clamped"] > 5 * k["cantilever"], k


def test_contact_truth_and_geometry():
    world = ready_world("rigid_flat", "endowrist5", render=False)
    assert not world.contact() and world.contact_info()["plate"].force_n == 0.0
    assert world.arm.move_jp(np.array([1.3, 0.0, 0.0])).wait(20.0)
    world.arm.advance(0.5)
    info = world.contact_info()["plate"]
    assert world.contact() and info.in_contact and info.force_n > 0.01
    assert 0 <= info.penetration_m < 0.0005  # stiff contact: markers never hidden inside
    geoms = world.geometry()
    kinds = {g.kind for g in geoms}
    assert kinds == {"robot", "obstacle"}
    bands = [g for g in geoms if g.name.startswith("band_")]
    assert len(bands) == len(world.markers) and all(g.rgba.max() == 1.0 for g in bands)
    assert any(g.name == "obs_plate__geom" and g.type == "box" for g in geoms)
    world.close()
