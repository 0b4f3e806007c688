"""Persistent excitation (app/control/excitation.py): a step stuck at one corner of the box
leaves Ĵ wrong along the inputs that always moved together; the excited step learns them,
never leaves the step box or the inequality rows, and is off when P is well conditioned."""

from __future__ import annotations

import numpy as np

from app.control.excitation import excite, least_excited
from app.control.rls import rls_update
from app.control.step import constrained_step

SCALE = np.array([5e-5, 5e-5, 0.02])
J_TRUE = np.array([[15000.0, -15000.0, 2.0], [3000.0, 2000.0, -35.0]])


def _run(fraction: float, steps: int = 60) -> tuple[np.ndarray, list[np.ndarray]]:
    """Drive a linear plant toward a far goal; Ĵ starts with the right first row sum only."""
    J = J_TRUE + np.array([[0.0, 0.0, 0.0], [9000.0, 9000.0, 0.0]])  # wrong co-pull column
    P = np.eye(3)
    e = np.array([-400.0, -300.0])  # far: the step stays at the box's corner
    lb, ub = -SCALE, SCALE
    moves, sign = [], 1.0
    for _ in range(steps):
        dth = constrained_step(J, e, lb, ub).dtheta
        dth, sign = excite(
            dth,
            P=P,
            scale=SCALE,
            lb=lb,
            ub=ub,
            G=None,
            h=None,
            fraction=fraction,
            ratio=10.0,
            sign=sign,
        )
        sign = -sign if sign else 1.0
        moves.append(dth)
        dg = J_TRUE @ dth
        e = e + dg
        upd, P = rls_update(J, P, dth, dg, SCALE, 0.9)
        J = upd.J
    return J, moves


def test_without_excitation_the_unexcited_column_stays_wrong_and_with_it_is_learned():
    J_plain, moves = _run(0.0)
    assert np.allclose(moves[-1], moves[-2])  # one corner, every step
    J_exc, _ = _run(0.5)
    err = lambda J: float(np.linalg.norm((J - J_TRUE) * SCALE))  # noqa: E731 - px per full step
    assert err(J_plain) > 0.3
    assert err(J_exc) < 0.1 * err(J_plain)


def test_a_well_conditioned_covariance_adds_nothing():
    dth = np.array([5e-5, -5e-5, 0.01])
    out, used = excite(
        dth,
        P=np.eye(3),
        scale=SCALE,
        lb=-SCALE,
        ub=SCALE,
        G=None,
        h=None,
        fraction=0.5,
        ratio=10.0,
    )
    assert np.array_equal(out, dth) and used == 0.0
    assert least_excited(np.eye(3), 10.0) is None
    assert least_excited(np.diag([1.0, 0.01, 0.01]), 10.0) is not None


def test_the_excited_step_keeps_the_box_and_the_rows_or_is_not_excited():
    rng = np.random.default_rng(3)
    G = np.array([[-1.0, -1.0, 0.0]])  # the cm3's cable coupling at its edge: no co-payout
    h = np.array([0.0])
    for _ in range(200):
        P = np.diag(rng.uniform(0.001, 3.0, 3))
        dth = rng.uniform(-1, 1, 3) * SCALE
        if (G @ dth)[0] > h[0]:
            dth[:2] = np.abs(dth[:2])
        out, used = excite(
            dth,
            P=P,
            scale=SCALE,
            lb=-SCALE,
            ub=SCALE,
            G=G,
            h=h,
            fraction=0.5,
            ratio=10.0,
        )
        assert np.all(out >= -SCALE - 1e-15) and np.all(out <= SCALE + 1e-15)
        assert (G @ out)[0] <= 1e-12
