"""Per-component weights (weighted least-squares step, weighted EDE) and 3-D points in the
DD-PMI controller."""

from __future__ import annotations

import numpy as np
import pytest

from app.control import DDPMIController, Overlay, paper_config
from app.control.config import ControllerConfig, J0Config


def _known(J, weights=None, feature=None, eps=0.0):
    """A controller that keeps Ĵ = J (β = 0) and has no filter lag."""
    n = J.shape[1]
    cfg = ControllerConfig(
        beta=0.0,
        j0=J0Config(mode="matrix", matrix=tuple(map(tuple, J))),
        eps=eps,
        filter_lambda=float("inf"),
    )
    return DDPMIController(cfg, feature or Overlay(), n, weights=weights)


def test_weights_decide_which_component_an_infeasible_goal_favours():
    # one input, two features that it moves equally: Γd = (10, -10) cannot be met
    J = np.array([[1.0], [1.0]])
    points = np.zeros((1, 2))
    plain = _known(J)
    plain.set_goal(np.array([10.0, -10.0]))
    assert plain.step(np.zeros(1), points).dtheta[0] == pytest.approx(0.0, abs=1e-6)
    for w in ((100.0, 1.0), (1.0, 100.0), (3.0, 2.0)):
        ctrl = _known(J, weights=np.array(w))
        ctrl.set_goal(np.array([10.0, -10.0]))
        step = ctrl.step(np.zeros(1), points).dtheta[0]
        # argmin (w0 (x - 10))² + (w1 (x + 10))²
        assert step == pytest.approx(
            10.0 * (w[0] ** 2 - w[1] ** 2) / (w[0] ** 2 + w[1] ** 2), rel=1e-4
        )


def test_weighted_ede_and_unweighted_error():
    ctrl = _known(np.eye(2, 3), weights=np.array([1.0, 10.0]), eps=0.5)
    ctrl.set_goal(np.array([3.0, 4.0]))
    ctrl.step(np.zeros(3), np.zeros((1, 2)))
    s = ctrl.state
    np.testing.assert_allclose(s.error, [-3.0, -4.0])
    assert s.ede == pytest.approx(np.hypot(3.0, 40.0))
    np.testing.assert_array_equal(ctrl.weights, [1.0, 10.0])
    ctrl.set_weights(None)
    assert ctrl.weights is None


@pytest.mark.parametrize("bad", [np.array([1.0]), np.array([1.0, 0.0]), np.array([1.0, np.inf])])
def test_bad_weights_are_refused(bad):
    with pytest.raises(ValueError, match="weights"):
        DDPMIController(paper_config(3, (0.1, 0.1, 0.1)), Overlay(), 3, weights=bad)


def test_three_d_points_run_the_same_controller():
    """A 3-D overlay (a sensor's tip, mm) converges on a linear plant like the 2-D one."""
    A = np.array([[20.0, -5.0, 3.0], [4.0, 15.0, -6.0], [-3.0, 2.0, 18.0]])  # mm per rad
    p0 = np.array([110.0, -170.0, -150.0])
    ctrl = DDPMIController(paper_config(3, (0.05, 0.05, 0.05)), Overlay(1, point_dim=3), 3)
    goal = p0 + A @ np.array([0.3, -0.2, 0.25])
    ctrl.set_goal(goal)
    theta = np.zeros(3)
    with pytest.raises(ValueError, match=r"\(1, 3\)"):
        ctrl.step(theta, np.zeros((1, 2)))
    for _ in range(400):
        out = ctrl.step(theta, (p0 + A @ theta).reshape(1, 3))
        if out.status == "converged":
            break
        theta = theta + out.dtheta
    assert out.status == "converged" and ctrl.state.ede <= 1.0
