r"""Nominal kinematics of the two robots (constant curvature) and the true camera, for ``pmd``.

The a-priori model-dependent baseline (:mod:`app.control.baselines.pmd`) needs what a
classical controller would have: the robot's design kinematics and a calibrated camera.
This module gives it the *nominal* robot (inextensible cables, no slack, no hysteresis,
no gravity, no contact) as one constant-curvature arc, and the simulator's *true*
(perturbed) pinhole camera (so the only model error is the robot and its environment).

Bend of the flexible section, as a rotation vector ω ⟂ x̂ in the base frame:

* ``cm3``: inputs (tendon A m, tendon B m, roll rad); the antagonistic pair shortens the
  −z side by d·φ, so :math:`φ = (q_A - q_B) / (2d)` about +y (tip towards −z);
* ``endowrist5``: inputs (wrist pitch rad, wrist yaw rad, roll rad); the wrist angles are the
  total bends: ω = (0, pitch, yaw) (pitch towards −z, yaw towards +y).

A point at arc fraction ``s`` of the flexible length ``L``, with φ = ‖ω‖ and â = ω/φ:

.. math::

    p(s) = R_x(\mathrm{roll})\, L \left[\frac{\sin φs}{φ}\,\hat x
           + \frac{1 - \cos φs}{φ}\,(\hat a \times \hat x)\right]

(the straight limit ``p = sL x̂`` for φ → 0), projected with the true camera. Frames as in
:mod:`sim.robots`: the base of the flexible section is the world origin, +x along the robot.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from sim.projection import PinholeCamera
from sim.robots import RobotDesign, get_design


def marker_fractions(design: RobotDesign) -> np.ndarray:
    """Arc fraction of each marker's centre, ``(M,)`` (the tip band sits half a band inside)."""
    L = design.flex_length_m
    s = [min(m.fraction * L, L - design.band_length_m / 2) / L for m in design.markers]
    return np.array(s)


def bend_vector(design: RobotDesign, theta: np.ndarray) -> np.ndarray:
    """Nominal bend ω of the flexible section, ``(3,)`` rad, from the inputs θ ``(3,)``."""
    if design.planes == 1:
        phi = (theta[0] - theta[1]) / (2.0 * design.tendon_offset_m)
        return np.array([0.0, phi, 0.0])
    return np.array([0.0, theta[0], theta[1]])


def arc_points(design: RobotDesign, theta: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Nominal world positions ``(K, 3)`` m of the axis points at arc ``fractions`` ``(K,)``."""
    theta = np.asarray(theta, dtype=float)
    omega = bend_vector(design, theta)
    phi = float(np.linalg.norm(omega))
    s = np.asarray(fractions, dtype=float)[:, None]
    L = design.flex_length_m
    if phi < 1e-9:
        p = s * np.array([L, 0.0, 0.0])
    else:
        side = np.cross(omega / phi, np.array([1.0, 0.0, 0.0]))
        p = L * (
            np.sin(phi * s) / phi * np.array([1.0, 0.0, 0.0]) + (1 - np.cos(phi * s)) / phi * side
        )
    c, si = np.cos(theta[-1]), np.sin(theta[-1])
    roll = np.array([[1.0, 0.0, 0.0], [0.0, c, -si], [0.0, si, c]])
    return p @ roll.T


class NominalModel:
    """Constant-curvature robot plus a pinhole camera: θ -> marker pixels."""

    def __init__(self, robot: str, camera: PinholeCamera) -> None:
        """Args:
        robot: ``"endowrist5"`` or ``"cm3"``.
        camera: the camera model (for ``pmd``: the true one, :meth:`sim.SimWorld.pinhole`).
        """
        self.design = get_design(robot)
        self.camera = camera
        self._fractions = marker_fractions(self.design)

    def marker_positions(self, theta: np.ndarray) -> np.ndarray:
        """``(M, 3)`` nominal world positions of every marker, m."""
        return arc_points(self.design, theta, self._fractions)

    def points(self, theta: np.ndarray) -> np.ndarray:
        """``(M, 2)`` nominal pixels of every marker (NaN behind the camera)."""
        return self.camera.project(self.marker_positions(theta))

    def points_fn(self, indices: Sequence[int]) -> Callable[[np.ndarray], np.ndarray]:
        """θ -> pixels ``(len(indices), 2)`` of the markers a feature uses, in that order."""
        idx = list(indices)
        fractions = self._fractions[idx]

        def fn(theta: np.ndarray) -> np.ndarray:
            return self.camera.project(arc_points(self.design, theta, fractions))

        return fn


def nominal_model(world) -> NominalModel:
    """The nominal model of ``world``'s robot with ``world``'s true (perturbed) camera."""
    return NominalModel(world.robot, world.pinhole())
