"""PSM + instrument kinematics: the dVRK 2.4 DH chain, its Jacobians and inverse."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.crtk.jointmap import load_joint_map
from app.backend.crtk.simulated.psm_kinematics import psm_kinematics, rotation_error


def chain(name: str):
    jm = load_joint_map(name)
    kin = psm_kinematics(jm.names(), jm.lower, jm.upper)
    assert kin is not None
    return kin


def random_q(kin, rng, margin: float = 0.3) -> np.ndarray:
    span = kin.upper - kin.lower
    q = kin.lower + span * (margin + (1 - 2 * margin) * rng.random(len(span)))
    for i, j in kin.pairs:
        q[j] = q[i]
    return q


def test_tools_are_picked_by_the_joint_map() -> None:
    assert chain("snake5mm").tool == "5MM_NEEDLE_DRIVER_400117"
    assert chain("needle_driver8mm").tool == "LARGE_NEEDLE_DRIVER_400006"
    jm = load_joint_map("cm3_discs")
    assert psm_kinematics(jm.names(), jm.lower, jm.upper) is None  # no tool: joint space only


@pytest.mark.parametrize("name", ["snake5mm", "needle_driver8mm"])
def test_jacobian_matches_finite_differences(name: str) -> None:
    kin = chain(name)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = random_q(kin, rng)
        jac, num = kin.spatial_jacobian(q), np.zeros((6, len(q)))
        for k in range(len(q)):
            dq = np.zeros(len(q))
            dq[k] = 1e-7
            a, b = kin.forward(q + dq), kin.forward(q - dq)
            num[:3, k] = (a[:3, 3] - b[:3, 3]) / 2e-7
            num[3:, k] = rotation_error(a[:3, :3], b[:3, :3]) / 2e-7
        assert np.allclose(jac, num, atol=1e-6)
        r = kin.forward(q)[:3, :3]
        body = kin.body_jacobian(q)
        assert np.allclose(r @ body[:3], jac[:3]) and np.allclose(r @ body[3:], jac[3:])


def test_insertion_moves_the_tip_along_the_shaft_through_the_rcm() -> None:
    kin = chain("needle_driver8mm")
    q = np.zeros(6)
    q[2] = 0.1
    deeper = q.copy()
    deeper[2] += 0.05
    step = kin.forward(deeper)[:3, 3] - kin.forward(q)[:3, 3]
    assert np.linalg.norm(step) == pytest.approx(0.05)
    shaft = kin.forward(q, count=3)  # the insertion frame: its z is the shaft axis
    assert np.allclose(np.cross(step, shaft[:3, 2]), 0.0, atol=1e-9)


@pytest.mark.parametrize("name", ["snake5mm", "needle_driver8mm"])
def test_inverse_kinematics_round_trips_and_keeps_pairs_equal(name: str) -> None:
    kin = chain(name)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = random_q(kin, rng)
        start = np.clip(q + 0.05 * rng.standard_normal(len(q)), kin.lower, kin.upper)
        result = kin.inverse(kin.forward(q), start)
        assert result.ok, result.message
        assert np.allclose(kin.forward(result.q), kin.forward(q), atol=2e-5)
        assert np.all(result.q >= kin.lower) and np.all(result.q <= kin.upper)
        for i, j in kin.pairs:
            assert result.q[i] == pytest.approx(result.q[j])


def test_unreachable_pose_fails_within_the_limits() -> None:
    kin = chain("snake5mm")
    goal = np.eye(4)
    goal[:3, 3] = [0.0, 0.0, -0.5]  # past full insertion
    result = kin.inverse(goal, np.array([0, 0, 0.12, 0, 0, 0, 0, 0.0]))
    assert not result.ok and "did not converge" in result.message
    assert np.all(result.q >= kin.lower) and np.all(result.q <= kin.upper)
