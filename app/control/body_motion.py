r"""A data-driven model of how every tracked point moves with the inputs (for the phase monitor).

The controller's Ĵ maps Δθ to its goal features only, and Broyden adapts it within a step
or two to whatever the robot does, contact included. The phase monitor needs the opposite:
a slowly learned model of *free* motion of the whole body, that it can freeze while it
suspects contact and compare the measured motion against. This is it, model-free like Ĵ:

.. math::

    \Delta X_k = X_k - X_{k-w} \approx J_b\, \Delta\theta_k, \qquad
    \Delta\theta_k = \theta_k - \theta_{k-w}

over a window of ``w`` control steps (raw points and inputs: the difference of two noisy
samples has the same noise whatever ``w``, while the motion grows with it), with
:math:`X \in R^{2M}` all tracked points stacked and :math:`J_b` estimated by recursive least
squares with forgetting :math:`\lambda` (effective memory :math:`1/(1-\lambda)` windows).
Inputs are scaled by the controller's step box Δθmax when it is given (else by their
largest window move so far), so that the covariance does not depend on joint units; a
window that moves an input by more than ``max_scaled_move`` boxes is no control step (the
homing move before probing, a jog) and is neither learned from nor judged: before this
rule one homing jump set the EndoWrist's scale, every later control step looked too small
to learn from, and the monitor never armed.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import NamedTuple

import numpy as np


@dataclasses.dataclass(frozen=True)
class BodyMotionConfig:
    """Window and estimator of :class:`BodyMotion`."""

    window: int = 3
    """Steps between the two samples whose difference is one observation (3: a probe's move
    and its settle calls, three calls, in one window, so probing teaches the settled motion; the
    EndoWrist's best linear fit then predicts free motion to r = 0.99, 10-90 % 0.6-1.3,
    against 0.2-1.8 per single step: docs/design/control.md)."""
    forgetting: float = 0.99
    """RLS forgetting factor λ per learned window (memory ≈ 1/(1 − λ) windows)."""
    initial_covariance: float = 1e3
    """RLS covariance at reset, per scaled input (large: the first moves dominate)."""
    min_scaled_move: float = 0.2
    """Smallest ‖Δθ / scale‖ that is learned from (smaller moves carry mostly noise)."""
    max_scaled_move: float = 3.0
    """A window moving an input by more than this many step boxes is skipped (with a
    given scale only)."""
    max_covariance: float = 1e3
    """Trace of the covariance (scaled inputs) is clamped to this: anti-windup in the
    directions a long straight move does not excite."""


class Window(NamedTuple):
    """One observation: measured and predicted motion of all points over the window."""

    dx: np.ndarray
    """Measured ΔX, ``(2M,)`` px."""
    dtheta: np.ndarray
    """Input change Δθ, ``(n,)`` joint units."""
    prediction: np.ndarray
    """J_b Δθ of the current estimate, ``(2M,)`` px."""
    uncertainty: float
    """ΔθᵀPΔθ of the scaled inputs: ≪ 1 when the estimate has seen such moves."""


class BodyMotion:
    """Windowed all-points motion and its RLS model; :meth:`observe` once per step."""

    def __init__(self, config: BodyMotionConfig | None = None) -> None:
        self.config = config or BodyMotionConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the samples and the model."""
        self._buf: collections.deque[tuple[np.ndarray, np.ndarray]] = collections.deque(
            maxlen=self.config.window + 1
        )
        self._J = np.zeros((0, 0))  # empty until the first sample gives the sizes
        self._P = np.zeros((0, 0))
        self._scale = np.zeros(0)
        self.updates = 0

    @property
    def jacobian(self) -> np.ndarray | None:
        """J_b, ``(2M, n)`` (None before the first sample)."""
        return None if self._J.size == 0 else self._J.copy()

    def observe(
        self,
        theta: np.ndarray,
        points: np.ndarray,
        valid: np.ndarray | None = None,
        scale: np.ndarray | None = None,
    ) -> Window | None:
        """Add one sample; the window ending here, or None (a lost or non-finite point, a
        move larger than ``max_scaled_move`` step boxes, or not enough samples yet: the
        window restarts). ``scale``: the step box Δθmax per input (None: running max)."""
        th = np.asarray(theta, dtype=float).ravel()
        x = np.asarray(points, dtype=float).ravel()
        ok = bool(np.all(np.isfinite(th)) and np.all(np.isfinite(x)))
        if valid is not None:
            ok = ok and bool(np.all(valid))
        if self._J.size == 0 or self._J.shape != (x.size, th.size):
            self._J = np.zeros((x.size, th.size))
            self._P = np.eye(th.size) * self.config.initial_covariance
            self._scale = np.zeros(th.size)
            self._buf.clear()
            self.updates = 0
        if not ok:
            self._buf.clear()
            return None
        self._buf.append((th, x))
        if len(self._buf) <= self.config.window:
            return None
        (th0, x0), (th1, x1) = self._buf[0], self._buf[-1]
        dth = th1 - th0
        box = None if scale is None else np.asarray(scale, dtype=float).ravel()
        if box is not None and box.shape == th.shape and np.all(box > 0):
            if np.any(np.abs(dth) > self.config.max_scaled_move * self.config.window * box):
                self._buf.clear()
                self._buf.append((th, x))
                return None
            self._scale = box
        else:
            self._scale = np.maximum(self._scale, np.abs(dth))
        z = self._scaled(dth)
        return Window(x1 - x0, dth, self._J @ dth, float(z @ self._P @ z))

    def learn(self, w: Window, weight: float = 1.0) -> bool:
        """RLS update with window ``w`` weighted by ``weight`` in (0, 1] (skipped for too
        small moves); True when applied."""
        cfg = self.config
        z = self._scaled(w.dtheta)
        if float(np.linalg.norm(z)) < cfg.min_scaled_move:
            return False
        s = np.where(self._scale > 0, self._scale, 1.0)
        Jz = self._J * s  # the model in scaled inputs
        Pz = self._P @ z
        lam = 1.0 - weight * (1.0 - cfg.forgetting)  # forget in proportion to what is learned
        g = weight * Pz / (lam + weight * (z @ Pz))
        Jz = Jz + np.outer(w.dx - Jz @ z, g)
        P = (self._P - np.outer(g, Pz)) / lam
        tr = float(np.trace(P))
        if tr > cfg.max_covariance:
            P *= cfg.max_covariance / tr
        self._J, self._P = Jz / s, 0.5 * (P + P.T)
        self.updates += 1
        return True

    def _scaled(self, dth: np.ndarray) -> np.ndarray:
        s = self._scale
        out: np.ndarray = np.divide(dth, s, out=np.zeros_like(dth), where=s > 0)
        return out
