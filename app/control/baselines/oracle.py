"""The ``oracle`` baseline: DD-PMI's step with the true Jacobian at every step (upper bound).

The true Jacobian comes from outside the control package (the simulator's
``SimWorld.oracle_jacobian``: finite differences of the settled pose, see
docs/design/simulator.md). Any estimator under the same step law can at best match
this controller; its steps to ε are the yardstick the battery divides by.
"""

from __future__ import annotations

import numpy as np

from app.control.baselines.known_jacobian import JacobianFn, KnownJacobianController
from app.control.config import ControllerConfig
from app.control.features import FeatureFunction


def oracle_controller(
    config: ControllerConfig,
    feature: FeatureFunction,
    n_joints: int,
    true_jacobian: JacobianFn,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
    coupling: tuple[np.ndarray, np.ndarray] | None = None,
) -> KnownJacobianController:
    """A controller that asks ``true_jacobian(θ)`` for dΓ/dθ before every step.

    Args:
        config: filter, ε, step box, solver (learning fields are ignored).
        feature: Γ(v); ``true_jacobian`` must differentiate this same feature.
        n_joints: n.
        true_jacobian: θ ``(n,)`` -> dΓ/dθ ``(N, n)`` of the real plant at its current state.
        limits: absolute joint limits, or None.
        coupling: the arm's absolute input coupling ``(A, b)``, or None.
    """
    return KnownJacobianController(
        config, feature, n_joints, true_jacobian, limits, name="oracle", coupling=coupling
    )
