r"""Feedback feature vector (FFV) functions Γ(v) with their analytic Jacobians dΓ/dv.

The image points of the ``M`` tracked features are stacked as
``v = [u1, v1, u2, v2, ...]`` (px, image frame: ``u`` right, ``v`` down), and a feature
function maps them to the feedback feature vector ``Γ ∈ R^N`` (paper, eq. "FFV").

Sign convention, written once for the whole code base:

.. math::

    e = Γ - Γ_d

is the *error* (paper: :math:`\widetilde{Γ}`); the controller asks for the feature change
``ΔΓ = -e``. Use :func:`feature_error` rather than writing the subtraction again.

Degenerate inputs (coincident or collinear points for the curvature) return a defined,
finite value with ``degenerate=True``; no function here ever returns NaN for finite input.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class FeatureValue(NamedTuple):
    """Value of a feature function at one set of points."""

    gamma: np.ndarray
    """Γ, shape ``(N,)`` (px for overlay, 1/px for curvature, px for radius)."""
    jacobian: np.ndarray
    """dΓ/dv, shape ``(N, 2M)``, with ``v`` stacked as ``[u1, v1, u2, v2, ...]``."""
    degenerate: bool
    """True when the points are coincident or collinear: the value is defined and finite
    but the feature is at a singular point (e.g. a straight robot for the radius)."""


@runtime_checkable
class FeatureFunction(Protocol):
    """Γ(v): a map from ``M`` image points to ``N`` features.

    A feature of 3-D points (a sensor's positions) also has ``point_dim = 3``; the
    controller reads ``getattr(feature, "point_dim", 2)``.
    """

    @property
    def num_points(self) -> int:
        """M, the number of image points the feature needs."""
        ...

    @property
    def dim(self) -> int:
        """N, the dimension of Γ."""
        ...

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """Evaluate Γ and dΓ/dv at ``points`` of shape ``(M, 2)`` px."""
        ...


def feature_error(gamma: np.ndarray, gamma_d: np.ndarray) -> np.ndarray:
    """The control error ``e = Γ − Γd`` (the one place this sign is written).

    Args:
        gamma: current features Γ, shape ``(N,)``.
        gamma_d: goal Γd, shape ``(N,)``.

    Returns:
        ``e``, shape ``(N,)``; the controller drives it to zero by asking for ``ΔΓ = −e``.
    """
    e: np.ndarray = gamma - gamma_d
    return e


def _check_points(points: np.ndarray, m: int, d: int = 2) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.shape != (m, d):
        raise ValueError(f"expected points of shape ({m}, {d}), got {p.shape}")
    return p


@dataclasses.dataclass(frozen=True)
class Overlay:
    """Overlay FFV (paper eq. "overlaying"): Γ = v, the stacked pixels of ``M`` points.

    With ``point_dim=3`` the points are 3-D sensor positions (EM tracker, FBG fibre; mm in
    the sensor's own frame) and Γ stacks them the same way: ``[x1, y1, z1, x2, ...]``.
    """

    num_points: int = 1
    """M, the number of overlaid points (N = D·M)."""
    point_dim: int = 2
    """D, coordinates per point: 2 (image, px) or 3 (a 3-D sensor, mm)."""

    def __post_init__(self) -> None:
        if self.num_points < 1:
            raise ValueError(f"Overlay needs num_points >= 1, got {self.num_points}")
        if self.point_dim not in (2, 3):
            raise ValueError(f"Overlay point_dim must be 2 or 3, got {self.point_dim}")
        eye = np.eye(self.point_dim * self.num_points)
        eye.flags.writeable = False
        object.__setattr__(self, "_eye", eye)

    @property
    def dim(self) -> int:
        """N = D·M."""
        return self.point_dim * self.num_points

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """Γ = v (a copy), dΓ/dv = I (shared, read-only)."""
        p = _check_points(points, self.num_points, self.point_dim)
        return FeatureValue(p.reshape(-1).copy(), self._eye, False)  # type: ignore[attr-defined]


class _Kappa(NamedTuple):
    kappa: float
    grad: np.ndarray  # (6,)
    degenerate: bool


def _signed_curvature(p: np.ndarray, min_length: float, collinear_tol: float) -> _Kappa:
    r"""Signed curvature of the circle through three points and its gradient.

    With :math:`a = v_1 - v_2`, :math:`b = v_2 - v_3`, :math:`c = v_3 - v_1` and the 2-D cross
    product :math:`a \times b = a_u b_v - a_v b_u`,

    .. math::

        κ_s = \frac{2\,(a \times b)}{\|a\|\,\|b\|\,\|c\|},\qquad
        dκ_s = \frac{2\,d(a \times b)}{\|a\|\|b\|\|c\|}
               - κ_s \Big(\frac{d\|a\|}{\|a\|} + \frac{d\|b\|}{\|b\|} + \frac{d\|c\|}{\|c\|}\Big)

    which stays finite on collinear points (κ_s = 0). Coincident points (a side shorter than
    ``min_length`` px) give κ = 0 and a zero gradient.
    """
    v1, v2, v3 = p[0], p[1], p[2]
    a, b, c = v1 - v2, v2 - v3, v3 - v1
    la, lb, lc = math.hypot(*a), math.hypot(*b), math.hypot(*c)
    if min(la, lb, lc) < min_length:
        return _Kappa(0.0, np.zeros(6), True)
    cross = a[0] * b[1] - a[1] * b[0]
    prod = la * lb * lc
    kappa = 2.0 * cross / prod
    # d(cross)/dv_i for i = 1, 2, 3 (a = v1 - v2, b = v2 - v3)
    dca = np.array([b[1], -b[0]])  # d cross / d a
    dcb = np.array([-a[1], a[0]])  # d cross / d b
    dcross = np.concatenate([dca, dcb - dca, -dcb])
    # d|a|/dv, d|b|/dv, d|c|/dv divided by the lengths (c = v3 - v1)
    ua, ub, uc = a / la**2, b / lb**2, c / lc**2
    dlog = np.concatenate([ua - uc, ub - ua, uc - ub])
    grad = 2.0 * dcross / prod - kappa * dlog
    # |sin| of the angle between the two sides: collinear when ~0
    degenerate = abs(cross) / (la * lb) < collinear_tol
    return _Kappa(kappa, grad, degenerate)


@dataclasses.dataclass(frozen=True)
class Curvature:
    r"""Curvature FFV (paper eq. "curvature"): κ of the circle through three points, 1/px.

    .. math:: κ = \frac{2\|(v_1 - v_2) \times (v_2 - v_3)\|}{\|v_1 - v_2\|\|v_2 - v_3\|\|v_3 - v_1\|}

    The paper's κ is unsigned; ``signed=True`` keeps the sign of the cross product (positive
    when ``v1 → v2 → v3`` turns clockwise on screen, i.e. counter-clockwise in a y-up frame),
    which S-shape work needs.
    """

    signed: bool = False
    """Keep the sign of the cross product (False: the paper's |κ|)."""
    min_length_px: float = 1e-6
    """Sides shorter than this (px) count as coincident points: κ = 0, degenerate."""
    collinear_tol: float = 1e-9
    """|sin| of the angle at v2 below which the points count as collinear (degenerate)."""

    num_points: int = dataclasses.field(default=3, init=False)
    """M = 3."""
    dim: int = dataclasses.field(default=1, init=False)
    """N = 1."""

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """κ and dκ/dv; on exactly collinear points the unsigned κ uses the one-sided
        derivative of the signed one (a valid subgradient of |κ_s|)."""
        k = _signed_curvature(_check_points(points, 3), self.min_length_px, self.collinear_tol)
        kappa, grad = k.kappa, k.grad
        if not self.signed and kappa < 0.0:
            kappa, grad = -kappa, -grad
        return FeatureValue(np.array([kappa]), grad.reshape(1, 6), k.degenerate)


@dataclasses.dataclass(frozen=True)
class RadiusOfCurvature:
    r"""Radius-of-curvature FFV, Γ = 1/κ px (the paper's shape goal Γd = 1/κd = 300 px).

    A straight (or nearly straight) robot has an infinite radius; it is capped:

    .. math:: Γ = \min(1/κ,\ R_{max}),\qquad dΓ/dv = -\frac{1}{κ^2}\,dκ/dv \ \text{(0 when capped)}

    and flagged ``degenerate`` when capped or when the points are collinear/coincident.
    """

    max_radius_px: float = 1e4
    """Cap on the radius for straight/collinear points, px."""
    min_length_px: float = 1e-6
    """Sides shorter than this (px) count as coincident points (radius capped, degenerate)."""
    collinear_tol: float = 1e-9
    """|sin| threshold for collinear points, as in :class:`Curvature`."""

    num_points: int = dataclasses.field(default=3, init=False)
    """M = 3."""
    dim: int = dataclasses.field(default=1, init=False)
    """N = 1."""

    def __post_init__(self) -> None:
        if not self.max_radius_px > 0.0:
            raise ValueError(f"max_radius_px must be > 0 px, got {self.max_radius_px}")

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """Radius 1/|κ| (capped) and its gradient."""
        k = _signed_curvature(_check_points(points, 3), self.min_length_px, self.collinear_tol)
        kappa, grad = abs(k.kappa), (k.grad if k.kappa >= 0.0 else -k.grad)
        if kappa * self.max_radius_px <= 1.0:
            return FeatureValue(np.array([self.max_radius_px]), np.zeros((1, 6)), True)
        radius = 1.0 / kappa
        return FeatureValue(np.array([radius]), (-(radius**2) * grad).reshape(1, 6), k.degenerate)
