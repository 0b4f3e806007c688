r"""The ``pmd`` baseline: a priori model-dependent control (the classical approach).

The Jacobian comes from a *model* of robot and camera instead of from data:

.. math:: J(θ) = \frac{∂Γ}{∂v}\Big|_{v(θ)}\ \frac{∂v}{∂θ},\qquad v(θ) = π(K, R, t;\ p(θ))

with ``p(θ)`` the marker positions of a nominal kinematic model (for the benchmark:
constant curvature, :mod:`sim.nominal`), ``π`` the calibrated pinhole camera, ``∂Γ/∂v``
the feature's analytic Jacobian at the *modelled* points, and ``∂v/∂θ`` by central
differences of the model (cheap: the model is closed form). The step law is DD-PMI's
(:mod:`app.control.baselines.known_jacobian`), so the comparison isolates the model.

What the model does not know: cable stretch, slack and hysteresis, gravity sag, and above
all contact: an obstacle that blocks the tip leaves the model's J unchanged, so the
controller keeps pushing where the tip cannot go.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.control.baselines.known_jacobian import JacobianFn, KnownJacobianController
from app.control.config import ControllerConfig
from app.control.features import FeatureFunction

PointsModel = Callable[[np.ndarray], np.ndarray]
"""θ ``(n,)`` joint units -> modelled pixels of the feature's markers ``(M, 2)`` px."""


def model_jacobian(
    points_model: PointsModel, feature: FeatureFunction, deltas: np.ndarray
) -> JacobianFn:
    """J(θ) = ∂Γ/∂v · ∂v/∂θ of a point model, by central differences with steps ``deltas``.

    Args:
        points_model: θ -> modelled pixels ``(M, 2)`` of the feature's markers.
        feature: Γ(v) (gives ∂Γ/∂v analytically).
        deltas: finite-difference step per joint, ``(n,)`` joint units (> 0).

    Returns:
        θ -> J ``(N, n)``; raises ValueError when the model puts a point behind the camera.
    """
    h = np.asarray(deltas, dtype=float)
    if h.ndim != 1 or not (h > 0).all():
        raise ValueError(f"deltas must be a positive (n,) vector, got {h}")

    def jac(theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        v0 = np.asarray(points_model(theta), dtype=float)
        dv = np.empty((v0.size, h.size))
        for i, hi in enumerate(h):
            step = np.zeros_like(theta)
            step[i] = hi
            plus = np.asarray(points_model(theta + step), dtype=float).ravel()
            minus = np.asarray(points_model(theta - step), dtype=float).ravel()
            dv[:, i] = (plus - minus) / (2.0 * hi)
        if not (np.isfinite(v0).all() and np.isfinite(dv).all()):
            raise ValueError("the model puts a marker behind the camera")
        return feature(v0).jacobian @ dv

    return jac


def pmd_controller(
    config: ControllerConfig,
    feature: FeatureFunction,
    n_joints: int,
    points_model: PointsModel,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    fd_deltas: np.ndarray | None = None,
    coupling: tuple[np.ndarray, np.ndarray] | None = None,
) -> KnownJacobianController:
    """DD-PMI's step with the model Jacobian of ``points_model`` at the measured θ.

    Args:
        config: filter, ε, step box, solver (learning fields are ignored).
        feature: Γ(v).
        n_joints: n.
        points_model: θ -> modelled marker pixels ``(M, 2)``, in the feature's point order.
        limits: absolute joint limits, or None.
        fd_deltas: finite-difference steps ``(n,)``; None: 10 % of the step bound Δθmax.
        coupling: the arm's absolute input coupling ``(A, b)``, or None.
    """
    if fd_deltas is None:
        if config.step_max is None:
            raise ValueError("pmd needs fd_deltas or config.step_max")
        fd_deltas = 0.1 * np.asarray(config.step_max, dtype=float)
    fn = model_jacobian(points_model, feature, np.asarray(fd_deltas, dtype=float))
    return KnownJacobianController(
        config, feature, n_joints, fn, limits, name="pmd", coupling=coupling
    )
