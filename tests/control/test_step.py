"""The constrained least-squares step: feasibility, optimality (lsq_linear, KKT), backend
agreement, the direct DAQP call against qpsolvers, and failure handling."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear, nnls

from app.control.step import constrained_step

BACKENDS = ("daqp", "piqp")


@st.composite
def step_problems(draw, min_rows=0, max_rows=3, full_rank=False):
    N = draw(st.integers(1, 6))
    n = draw(st.integers(1, N if full_rank else 5))
    seed = draw(st.integers(0, 2**31))
    m = draw(st.integers(min_rows, max_rows))
    rng = np.random.default_rng(seed)
    J = rng.normal(0.0, 1.0, (N, n)) * 10.0 ** rng.uniform(0, 3)  # px per joint unit
    e = rng.normal(0.0, 1.0, N) * 10.0 ** rng.uniform(0, 2.5)  # px
    ub = rng.uniform(0.01, 0.2, n)
    lb = -rng.uniform(0.01, 0.2, n)
    G = rng.normal(size=(m, n)) if m else None
    h = rng.uniform(0.0, 0.05, m) if m else None  # h >= 0: Δθ = 0 is feasible
    return J, e, lb, ub, G, h


def objective(J, e, x, damping=0.0):
    r = J @ x + e
    return float(r @ r + damping * x @ x)


@settings(deadline=None, max_examples=150)
@given(step_problems(), st.sampled_from(BACKENDS))
def test_bounds_and_inequalities_always_hold(p, backend):
    J, e, lb, ub, G, h = p
    res = constrained_step(J, e, lb, ub, G, h, backend=backend)
    assert res.status == "optimal", res.reason
    assert (res.dtheta >= lb).all() and (res.dtheta <= ub).all()
    if G is not None:
        assert (G @ res.dtheta <= h + 1e-6 * np.maximum(1.0, np.abs(h))).all()
    # Δθ = 0 is feasible here, so the step never makes the residual worse than ‖e‖
    assert objective(J, e, res.dtheta) <= float(e @ e) * (1 + 1e-9) + 1e-9


@settings(deadline=None, max_examples=100)
@given(step_problems(max_rows=0), st.sampled_from(BACKENDS), st.sampled_from([0.0, 0.0, 1.0]))
def test_agrees_with_lsq_linear_when_only_bounds(p, backend, damping):
    J, e, lb, ub, _, _ = p
    res = constrained_step(J, e, lb, ub, backend=backend, damping=damping)
    n = J.shape[1]
    A = np.vstack([J, np.sqrt(damping) * np.eye(n)]) if damping else J
    b = np.concatenate([-e, np.zeros(n)]) if damping else -e
    ref = lsq_linear(A, b, bounds=(lb, ub), method="bvls", tol=1e-12)
    f_ref = objective(J, e, ref.x, damping)
    scale = 1.0 + float(e @ e)  # the objective at Δθ = 0: tolerances relative to it
    assert objective(J, e, res.dtheta, damping) == pytest.approx(f_ref, rel=1e-6, abs=1e-9 * scale)
    # unique minimiser: DAQP (the default) matches it to 1e-6 of the box; PIQP, an interior-
    # point method, only to its tolerance times the conditioning (objective checked above)
    if backend == "daqp" and np.linalg.matrix_rank(A) == n and np.linalg.cond(A) < 1e4:
        assert np.allclose(res.dtheta, ref.x, atol=1e-6 * np.abs(ub - lb).max())


def kkt_residual(J, e, lb, ub, G, h, x, tol=1e-7):
    """Smallest ‖∇f + Σ μ_i a_i‖ over μ >= 0 on the active constraints, relative to ‖∇f‖."""
    grad = 2 * J.T @ (J @ x + e)
    rows = [np.eye(len(x))[j] for j in np.flatnonzero(x >= ub - tol)]
    rows += [-np.eye(len(x))[j] for j in np.flatnonzero(x <= lb + tol)]
    if G is not None:
        rows += [G[i] for i in np.flatnonzero(G @ x >= h - tol * np.maximum(1, np.abs(h)))]
    scale = max(np.linalg.norm(grad), np.linalg.norm(J) ** 2 * 1e-3, 1e-12)
    if not rows:
        return np.linalg.norm(grad) / scale, 0
    _, resid = nnls(np.array(rows).T, -grad)
    return resid / scale, len(rows)


_TINY_ROW = (  # a fresh CI run's example: DAQP left a row of norm 2e-3 violated by 5e-5
    np.array([[-693.18293585]]),
    np.array([19.33075013]),
    np.array([-0.0588758]),
    np.array([0.06575342]),
    np.array([[0.00170612]]),
    np.array([0.02500802]),
)


@settings(deadline=None, max_examples=100)
@given(step_problems(min_rows=1, max_rows=3, full_rank=True), st.sampled_from(BACKENDS))
@example(_TINY_ROW, "daqp")
def test_kkt_conditions_hold_with_active_inequalities(p, backend):
    J, e, lb, ub, G, _ = p
    h = np.zeros(G.shape[0])  # through the origin: active whenever the unconstrained step crosses
    res = constrained_step(J, e, lb, ub, G, h, backend=backend)
    assert res.status == "optimal"
    resid, _ = kkt_residual(J, e, lb, ub, G, h, res.dtheta, tol=1e-6)
    assert resid < 1e-4


def test_kkt_example_with_an_active_inequality():
    J = np.array([[100.0, 0.0], [0.0, 100.0]])
    e = np.array([-10.0, -10.0])  # unconstrained step (0.1, 0.1)
    G, h = np.array([[1.0, 1.0]]), np.array([0.1])
    for backend in BACKENDS:
        res = constrained_step(J, e, np.full(2, -1.0), np.full(2, 1.0), G, h, backend=backend)
        assert np.allclose(res.dtheta, [0.05, 0.05], atol=1e-6)
        assert kkt_residual(J, e, -np.ones(2), np.ones(2), G, h, res.dtheta)[0] < 1e-6


@settings(deadline=None, max_examples=100)
@given(step_problems(max_rows=3), st.sampled_from([0.0, 0.5]))
def test_objective_agrees_across_backends(p, damping):
    J, e, lb, ub, G, h = p
    f = [
        objective(J, e, constrained_step(J, e, lb, ub, G, h, backend=b, damping=damping).dtheta)
        for b in BACKENDS
    ]
    # to the solvers' accuracy (primal tolerance ~1e-6 on Δθ): a fresh CI run's examples found
    # 7.17271e-4 against 7.17255e-4, inside it but outside the former 1e-9 (1 + ‖e‖²)
    assert f[0] == pytest.approx(f[1], rel=1e-5, abs=1e-7 * (1.0 + float(e @ e)))


@settings(deadline=None, max_examples=150)
@given(step_problems(max_rows=3), st.sampled_from([0.0, 0.0, 0.5]))
def test_direct_daqp_matches_qpsolvers_solve_ls(p, damping):
    J, e, lb, ub, G, h = p
    n = J.shape[1]
    R = np.vstack([J, np.sqrt(damping) * np.eye(n)]) if damping else J
    s = np.concatenate([-e, np.zeros(n)]) if damping else -e
    ref = qpsolvers.solve_ls(R, s, G, h, lb=lb, ub=ub, solver="daqp", eps_prox=1e-6)
    res = constrained_step(J, e, lb, ub, G, h, backend="daqp", damping=damping)
    assert ref is not None and res.status == "optimal"
    f, f_ref = objective(J, e, res.dtheta, damping), objective(J, e, ref, damping)
    assert f == pytest.approx(f_ref, rel=1e-6, abs=1e-9 * (1.0 + float(e @ e)))
    # the step itself where the minimiser is unique (N < n with λ = 0 has a set of them, and
    # DAQP's proximal iterations pick one by the units it solves in)
    if damping or np.linalg.matrix_rank(J) == n:
        assert np.allclose(res.dtheta, ref, atol=1e-6)


@st.composite
def mixed_unit_problems(draw):
    """cm3-like steps: two tendons in m (step bound 5e-5, ~4e5 px/m) beside a roll in rad
    (0.02, ~1e3 px/rad), the cable-pair rows ``−a − b <= h0`` and ``a + b <= h1``."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    N = int(rng.integers(1, 4))
    J = np.column_stack([rng.normal(0, 4e5, (N, 2)), rng.normal(0, 1e3, N)])
    w = np.array([5e-5, 5e-5, 0.02])
    lb, ub = -w * rng.uniform(0, 1, 3) ** 0.3, w * rng.uniform(0, 1, 3) ** 0.3
    G = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])
    h = np.array([rng.uniform(0, 5e-5), rng.uniform(0, 1e-4)])
    damping = draw(st.sampled_from([0.0, 1e-6])) * float(np.sum(J * J))
    return J, rng.normal(0, 10, N), lb, ub, G, h, damping


@settings(deadline=None, max_examples=200)
@given(mixed_unit_problems(), st.sampled_from(BACKENDS))
def test_mixed_units_keep_the_cable_pair_rows(p, backend):
    # solved in joint units only, DAQP's absolute tolerances broke the cable-pair row by up
    # to 1.4e-5 m (over a quarter of a tendon step) in 9 % of such problems, and a run faulted
    J, e, lb, ub, G, h, damping = p
    res = constrained_step(J, e, lb, ub, G, h, backend=backend, damping=damping)
    assert res.status == "optimal", res.reason
    assert (G @ res.dtheta <= h + 1e-9).all()
    assert objective(J, e, res.dtheta, damping) <= float(e @ e) * (1 + 1e-9) + 1e-9


def test_infeasible_inequalities_give_a_zero_step_with_a_reason():
    J, e = np.eye(2), np.ones(2)
    G, h = np.array([[1.0, 0.0]]), np.array([-1.0])  # Δθ0 <= -1 but Δθ0 >= -0.1
    for backend in BACKENDS:
        res = constrained_step(J, e, np.full(2, -0.1), np.full(2, 0.1), G, h, backend=backend)
        assert res.status == "failed" and res.reason
        assert np.array_equal(res.dtheta, np.zeros(2))


@pytest.mark.parametrize(
    ("args", "status"),
    [
        ((np.eye(2), np.ones(2), np.ones(2), -np.ones(2)), "infeasible"),
        ((np.full((2, 2), np.nan), np.ones(2), -np.ones(2), np.ones(2)), "invalid_input"),
        ((np.eye(2), np.array([np.inf, 0.0]), -np.ones(2), np.ones(2)), "invalid_input"),
        ((np.eye(2), np.ones(3), -np.ones(2), np.ones(2)), "invalid_input"),
        ((np.eye(2), np.ones(2), np.array([np.nan, 0.0]), np.ones(2)), "invalid_input"),
        (("not a matrix", np.ones(2), None, None), "invalid_input"),
    ],
)
def test_bad_input_never_raises(args, status):
    res = constrained_step(*args)
    assert res.status == status and res.reason
    assert not np.any(res.dtheta)


def test_unknown_backend_and_mismatched_inequalities():
    J, e, lb, ub = np.eye(2), np.ones(2), -np.ones(2), np.ones(2)
    assert constrained_step(J, e, lb, ub, backend="osqp").status == "invalid_input"
    assert constrained_step(J, e, lb, ub, np.ones((1, 3)), np.ones(1)).status == "invalid_input"
    assert constrained_step(J, e, lb, ub, np.ones((1, 2)), None).status == "invalid_input"


def test_unbounded_and_underdetermined():
    J, e = np.array([[1.0, 1.0, 0.0]]), np.array([-3.0])
    for backend in BACKENDS:
        res = constrained_step(J, e, None, None, backend=backend)
        assert res.status == "optimal"
        assert J @ res.dtheta == pytest.approx(-e, abs=1e-6)
