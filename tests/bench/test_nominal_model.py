"""sim.nominal: the constant-curvature model that the ``pmd`` baseline uses, against MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from app.control.baselines import model_jacobian
from app.control.features import Overlay
from sim.nominal import arc_points, bend_vector, nominal_model
from sim.robots import get_design


def test_straight_robot_lies_on_the_x_axis_and_roll_keeps_it_there():
    d = get_design("cm3")
    p = arc_points(d, np.array([0.0, 0.0, 0.7]), np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(
        p, [[0, 0, 0], [d.flex_length_m / 2, 0, 0], [d.flex_length_m, 0, 0]], atol=1e-12
    )


def test_bend_directions_follow_the_sim_conventions():
    cm3, ew = get_design("cm3"), get_design("endowrist5")
    tip = arc_points(cm3, np.array([0.001, -0.001, 0.0]), np.array([1.0]))[0]
    assert tip[2] < 0 and abs(tip[1]) < 1e-12  # tendon A bends towards -z
    assert bend_vector(cm3, np.array([0.001, -0.001, 0.0]))[1] == pytest.approx(
        0.002 / (2 * cm3.tendon_offset_m)
    )
    yaw_tip = arc_points(ew, np.array([0.0, 0.5, 0.0]), np.array([1.0]))[0]
    assert yaw_tip[1] > 0  # positive yaw bends towards +y
    rolled = arc_points(ew, np.array([0.5, 0.0, np.pi / 2]), np.array([1.0]))[0]
    assert rolled[1] > 0 and abs(rolled[2]) < 1e-9  # a quarter roll turns -z into +y


def test_endowrist_model_matches_the_simulator_in_free_space():
    with sim.SimWorld("free", robot="endowrist5", seed=0, render=False) as world:
        model = nominal_model(world)
        theta = world.arm.measured_js().position
        true = world.true_points()
        err = np.linalg.norm(model.points(theta) - true, axis=1)
        span = np.linalg.norm(true[-1] - true[0])  # base band to tip band, px
        assert err.max() < 0.15 * span  # the nominal wrist is close to the real one
        idx = list(world.feature_indices("tip"))
        feat = Overlay(1)
        J_model = model_jacobian(model.points_fn(idx), feat, np.array([1e-3, 1e-3, 2e-3]))(theta)
        J_true = world.oracle_jacobian(lambda p: feat(p[idx]).gamma, settle_s=0.4)
    for i in range(3):
        a, b = J_model[:, i], J_true[:, i]
        cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        assert cos > 0.9, (i, J_model, J_true)
