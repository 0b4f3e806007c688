"""The joint-limit margin term (app/control/limit_margin.py): rows only inside the margin,
zero cost at its inner edge, μ at the limit, and a step that then stops short of the limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.control import DDPMIController, Overlay, paper_config
from app.control.limit_margin import at_limit, limit_margin_rows

LIMITS = (np.array([-1.0, -2.0]), np.array([1.0, 2.0]))


def test_no_rows_inside_the_range_and_none_when_off():
    assert limit_margin_rows(np.zeros(2), LIMITS, 0.25, 100.0) is None
    assert limit_margin_rows(np.array([0.9, 0.0]), LIMITS, 0.0, 100.0) is None
    assert limit_margin_rows(np.array([0.9, 0.0]), LIMITS, 0.25, 0.0) is None


def test_the_cost_is_zero_at_the_margin_edge_and_mu_at_the_limit():
    for theta0, cost in ((0.75 + 1e-9, 0.0), (1.0, 100.0), (-1.0, 100.0)):
        R, r = limit_margin_rows(np.array([theta0, 0.0]), LIMITS, 0.25, 100.0)
        assert R.shape == (1, 2) and R[0, 1] == 0.0
        assert float(r[0] ** 2) == pytest.approx(cost, abs=1e-6)
    R, r = limit_margin_rows(np.array([0.9, -1.9]), LIMITS, 0.25, 100.0)
    assert R.shape == (2, 2)  # both inputs inside their margins


def test_the_step_stops_where_the_margin_outweighs_the_error():
    # one input, a goal 5 px beyond the limit: without the margin it runs to the limit; with
    # μ = 2500 px² the optimum of (100 θ − 105)² + μ ((θ − 0.75) / 0.25)² is θ = 0.81
    A = np.array([[100.0], [0.0]])
    base = dataclasses.replace(paper_config(1, (0.05,)), filter_lambda=np.inf)
    ends = {}
    for margin in (0.0, 0.25):
        cfg = dataclasses.replace(base, beta=0.0, limit_margin=margin, limit_weight=2500.0)
        ctrl = DDPMIController(cfg, Overlay(), 1, limits=(np.array([-1.0]), np.array([1.0])))
        ctrl.set_jacobian(A)
        ctrl.set_goal(np.array([105.0, 0.0]))  # 1.05 rad: 5 px beyond the limit
        theta = np.zeros(1)
        for _ in range(60):
            theta = (
                theta + ctrl.step(theta, (A @ theta).reshape(1, 2), theta_reference=theta).dtheta
            )
        ends[margin] = float(theta[0])
    assert ends[0.0] == pytest.approx(1.0)
    assert ends[0.25] == pytest.approx(0.81, abs=0.01)


def _reach_inside_the_margin(cap: bool) -> float:
    """Final EDE, px, for a goal at 0.95 rad of a ±1 rad input (inside its 0.25 margin)."""
    A = np.array([[100.0], [0.0]])
    cfg = dataclasses.replace(
        paper_config(1, (0.05,)),
        filter_lambda=np.inf,
        beta=0.0,
        limit_margin=0.25,
        limit_weight_error_cap=cap,
    )
    ctrl = DDPMIController(cfg, Overlay(), 1, limits=(np.array([-1.0]), np.array([1.0])))
    ctrl.set_jacobian(A)
    ctrl.set_goal(np.array([95.0, 0.0]))
    theta = np.zeros(1)
    for _ in range(80):
        out = ctrl.step(theta, (A @ theta).reshape(1, 2), theta_reference=theta)
        theta = theta + out.dtheta
    return abs(float(100.0 * theta[0]) - 95.0)


def test_the_capped_margin_never_holds_the_last_pixels_of_a_target():
    # μ = 100 px²: (100 θ − 95)² + 100 ((θ − 0.75) / 0.25)² has its optimum 2.8 px short;
    # capped at ‖e‖² the term shrinks with the error and the target is reached
    assert _reach_inside_the_margin(cap=False) == pytest.approx(2.76, abs=0.01)
    assert _reach_inside_the_margin(cap=True) <= 1.0


def _run_into_limit(on_stall: float, steps: int) -> list[float]:
    """θ0 over ``steps`` calls: two inputs with limits at ±1 rad, a goal 5 px beyond the
    first one's limit (the second is not needed)."""
    A = np.array([[100.0, 0.0], [0.0, 100.0]])
    cfg = dataclasses.replace(
        paper_config(2, (0.05, 0.05)),
        filter_lambda=np.inf,
        beta=0.0,
        stall_reprobe=True,
        limit_margin_on_stall=on_stall,
        limit_weight=2500.0,
    )
    limits = (np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    ctrl = DDPMIController(cfg, Overlay(), 2, limits=limits)
    ctrl.set_jacobian(A)
    ctrl.set_goal(np.array([105.0, 0.0]))
    theta, path = np.zeros(2), []
    for _ in range(steps):
        theta = theta + ctrl.step(theta, (A @ theta).reshape(1, 2), theta_reference=theta).dtheta
        path.append(round(float(theta[0]), 9))
    return path


def test_a_stall_at_a_limit_arms_the_margin_until_the_next_goal():
    off, armed = _run_into_limit(0.0, 120), _run_into_limit(0.25, 120)
    first = off.index(1.0)  # both run to the limit alike: the margin is off until a stall
    assert armed[: first + 1] == off[: first + 1]
    assert off[-1] == pytest.approx(1.0)  # a stall there re-probes and stays pinned
    assert armed[-1] == pytest.approx(0.81, abs=0.01)  # armed: back out of the margin


def test_the_stall_margin_is_validated():
    with pytest.raises(ValueError, match="limit_margin_on_stall"):
        DDPMIController(
            dataclasses.replace(paper_config(1, (0.05,)), limit_margin_on_stall=1.5), Overlay(), 1
        )


def test_at_limit_counts_the_inputs_one_step_from_a_limit():
    limits = (np.full(3, -1.0), np.full(3, 1.0))
    theta = np.array([0.96, -0.5, -0.99])
    step = np.full(3, 0.05)
    assert at_limit(theta, limits, -step, step).tolist() == [True, False, True]
    assert at_limit(theta, limits, -step / 10, step / 10).tolist() == [False, False, False]
    unbounded = np.full(3, np.inf)  # no step bound: only an input at the limit itself counts
    assert at_limit(theta, limits, -unbounded, unbounded).tolist() == [False, False, False]
    assert at_limit(np.array([1.0, 0.0, -1.0]), limits, -unbounded, unbounded).tolist() == [
        True,
        False,
        True,
    ]
