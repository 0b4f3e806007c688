r"""Shape FFV functions beyond the paper's single curvature: the S-shape and stacked goals.

The paper controls one constant-curvature C-shape; its feature framework covers more.

* :class:`SShape`: five body points, two **signed** curvatures of the consecutive segments
  ``(v1, v2, v3)`` and ``(v3, v4, v5)``; a C-shape has both of one sign, an S-shape opposite
  signs, so the two are told apart (the unsigned κ cannot).
* :class:`Stacked`: several feature functions side by side, each on its own slice of the
  points, e.g. "tip here, with this bend" (:func:`mixed_feature`). The components may have
  different units; the controller's per-component weights (a weighted least-squares step)
  put them on one scale.

Curvatures here are in **1/kpx** (per 1000 px, :data:`KPX`): 1/300 px is 3.33 /kpx, so the
numbers stay O(1) next to pixels. Signs follow :class:`app.control.features.Curvature`:
positive when ``v1 → v2 → v3`` turns clockwise on screen (u right, v down).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.control.features import (
    Curvature,
    FeatureFunction,
    FeatureValue,
    Overlay,
    _check_points,
    _signed_curvature,
)

#: Curvatures of the shape features are κ·KPX: 1/kpx (per 1000 px).
KPX = 1000.0


@dataclasses.dataclass(frozen=True)
class SShape:
    r"""Two signed curvatures of consecutive segments, Γ = KPX·[κ_s(v1,v2,v3), κ_s(v3,v4,v5)].

    .. math::

        Γ = s\,\begin{bmatrix} κ_s(v_1, v_2, v_3) \\ κ_s(v_3, v_4, v_5) \end{bmatrix},\qquad
        \frac{∂Γ}{∂v} = s \begin{bmatrix} ∇κ_1 & 0 \\ 0 & ∇κ_2 \end{bmatrix}
        \ \text{(the shared } v_3 \text{ column block gets both)}

    with :math:`κ_s = 2 (a \times b) / (\|a\|\|b\|\|c\|)` and its gradient from
    :func:`app.control.features._signed_curvature` (finite on collinear points).
    """

    scale: float = KPX
    """s: Γ = s·κ; the default gives 1/kpx (κ in 1/px times 1000)."""
    min_length_px: float = 1e-6
    """Sides shorter than this (px) count as coincident points (κ = 0, degenerate)."""
    collinear_tol: float = 1e-9
    """|sin| of the angle at the middle point below which a segment counts as straight."""

    num_points: int = dataclasses.field(default=5, init=False)
    """M = 5 (base to tip)."""
    dim: int = dataclasses.field(default=2, init=False)
    """N = 2."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"SShape scale must be finite and > 0, got {self.scale}")

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """Γ ``(2,)`` 1/kpx and dΓ/dv ``(2, 10)`` for points ``(5, 2)`` px."""
        p = _check_points(points, 5)
        k1 = _signed_curvature(p[0:3], self.min_length_px, self.collinear_tol)
        k2 = _signed_curvature(p[2:5], self.min_length_px, self.collinear_tol)
        jac = np.zeros((2, 10))
        jac[0, 0:6] = k1.grad
        jac[1, 4:10] = k2.grad
        gamma = self.scale * np.array([k1.kappa, k2.kappa])
        return FeatureValue(gamma, self.scale * jac, k1.degenerate or k2.degenerate)


@dataclasses.dataclass(frozen=True)
class Scaled:
    """A feature function times a constant: Γ = s·f(v), dΓ/dv = s·df/dv."""

    inner: FeatureFunction
    """f."""
    scale: float
    """s (finite, non-zero)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale != 0.0):
            raise ValueError(f"scale must be finite and non-zero, got {self.scale}")

    @property
    def num_points(self) -> int:
        """M of the inner feature."""
        return self.inner.num_points

    @property
    def dim(self) -> int:
        """N of the inner feature."""
        return self.inner.dim

    @property
    def point_dim(self) -> int:
        """D of the inner feature (2 unless it says otherwise)."""
        return int(getattr(self.inner, "point_dim", 2))

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """s·f(points)."""
        fv = self.inner(points)
        return FeatureValue(self.scale * fv.gamma, self.scale * fv.jacobian, fv.degenerate)


@dataclasses.dataclass(frozen=True)
class Stacked:
    r"""Several features stacked into one Γ, each reading its own points.

    With parts :math:`(f_j, I_j)` (a feature and the indices of the points it reads),

    .. math::

        Γ(v) = \begin{bmatrix} f_1(v_{I_1}) \\ f_2(v_{I_2}) \\ \vdots \end{bmatrix},\qquad
        \frac{∂Γ}{∂v}\Big|_{\text{rows } j,\ \text{cols of point } I_j[i]}
        = \frac{∂f_j}{∂v_{I_j[i]}}

    (columns of points read by several parts add up). All parts share the point dimension D.
    """

    parts: tuple[tuple[FeatureFunction, tuple[int, ...]], ...]
    """``((feature, point indices), ...)``; every index in ``[0, num_points)``."""
    num_points: int
    """M, the number of points the stacked feature reads."""

    def __post_init__(self) -> None:
        if not self.parts:
            raise ValueError("Stacked needs at least one part")
        dims = {int(getattr(f, "point_dim", 2)) for f, _ in self.parts}
        if len(dims) != 1:
            raise ValueError(f"stacked parts mix point dimensions {sorted(dims)}")
        for f, idx in self.parts:
            if len(idx) != f.num_points or not all(0 <= i < self.num_points for i in idx):
                raise ValueError(
                    f"part {f!r} reads {f.num_points} points; got indices {idx} of"
                    f" {self.num_points}"
                )

    @property
    def dim(self) -> int:
        """N, the sum of the parts' dimensions."""
        return sum(f.dim for f, _ in self.parts)

    @property
    def point_dim(self) -> int:
        """D, shared by every part."""
        return int(getattr(self.parts[0][0], "point_dim", 2))

    def __call__(self, points: np.ndarray) -> FeatureValue:
        """Γ ``(N,)`` and dΓ/dv ``(N, D·M)`` for points ``(M, D)``."""
        d = self.point_dim
        p = np.asarray(points, dtype=float)
        if p.shape != (self.num_points, d):
            raise ValueError(f"expected points of shape ({self.num_points}, {d}), got {p.shape}")
        gammas, jac, row, degenerate = [], np.zeros((self.dim, d * self.num_points)), 0, False
        for f, idx in self.parts:
            fv = f(p[list(idx)])
            gammas.append(fv.gamma)
            rows = slice(row, row + f.dim)
            for local, i in enumerate(idx):
                jac[rows, d * i : d * i + d] += fv.jacobian[:, d * local : d * local + d]
            row += f.dim
            degenerate = degenerate or fv.degenerate
        return FeatureValue(np.concatenate(gammas), jac, degenerate)


def mixed_feature() -> Stacked:
    """Tip overlay and one unsigned curvature: Γ = [u_tip, v_tip, KPX·κ(c1, c2, c3)].

    Points, in order: ``[tip, c1, c2, c3]`` (the tip may also be one of the curvature points;
    it is then simply read twice). Units: px, px, 1/kpx.
    """
    curvature = Scaled(Curvature(), KPX)
    return Stacked(parts=((Overlay(1), (0,)), (curvature, (1, 2, 3))), num_points=4)


def circle_through(p: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Centre ``(2,)`` and radius of the circle through three points ``(3, 2)``.

    Returns:
        None when the points are collinear or coincident (no finite circle).
    """
    a, b, c = np.asarray(p, dtype=float)
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-12 or not np.isfinite(d):
        return None
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def arc_through(p: np.ndarray, n: int = 24) -> np.ndarray:
    """A polyline ``(n, 2)`` px along the circle arc from p[0] through p[1] to p[2].

    Collinear points give the straight segment p[0] → p[2]; non-finite points give an empty
    ``(0, 2)`` array. This is the "fitted curve" drawn over the image.
    """
    p = np.asarray(p, dtype=float)
    if p.shape != (3, 2) or not np.isfinite(p).all():
        return np.zeros((0, 2))
    fit = circle_through(p)
    t = np.linspace(0.0, 1.0, n)
    if fit is None or fit[1] > 1e5:
        line: np.ndarray = p[0] + t[:, None] * (p[2] - p[0])
        return line
    centre, radius = fit
    ang = np.arctan2(p[:, 1] - centre[1], p[:, 0] - centre[0])
    # sweep from a0 to a2 in the direction that passes a1
    a0, a1, a2 = ang
    sweep = (a2 - a0) % (2 * math.pi)
    if (a1 - a0) % (2 * math.pi) > sweep:
        sweep -= 2 * math.pi
    th = a0 + t * sweep
    return centre + radius * np.stack([np.cos(th), np.sin(th)], axis=1)
