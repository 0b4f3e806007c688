r"""Constraints of the DD-PMI step, all turned into ``lb <= Δθ <= ub`` and ``G Δθ <= h``.

* Joint limits: ``lower <= θ_ref + Δθ <= upper`` intersected with the step box
  ``Δθmin <= Δθ <= Δθmax`` (:func:`step_bounds`).
* General joint-space inequalities ``A Δθ <= b`` (the paper's): passed through as ``G, h``.
* The arm's input coupling ``A θ <= b`` in absolute inputs (an actuator fact, e.g. the
  cm3's cable pair never both slack): ``G = A, h = b − A θ_ref`` (:func:`coupling_rows`).
* Feature-space inequalities on the predicted features ``Γ + Ĵ Δθ``:

  .. math:: C(Γ + Ĵ Δθ) \le d \ \Longrightarrow\ G = C Ĵ,\quad h = d - C Γ

  (:class:`LinearFeatureConstraint`), with two image-rectangle helpers for overlay
  features: keep a point inside a rectangle (:class:`KeepInRect`) or out of one
  (:class:`NoGoRect`, linearised as the half-plane of the rectangle's nearest side).

A feature constraint that is already violated is relaxed to "no worse than now"
(``h = max(d − CΓ, 0)``) so that Δθ = 0 stays feasible and the step can recover; the
linearisation uses the estimated Ĵ, so it holds to first order only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class Bounds(NamedTuple):
    """Simple bounds on Δθ."""

    lb: np.ndarray
    """Lower bounds, ``(n,)`` joint units (each <= 0)."""
    ub: np.ndarray
    """Upper bounds, ``(n,)`` joint units (each >= 0)."""


class LinearInequality(NamedTuple):
    """``G Δθ <= h``."""

    G: np.ndarray
    """``(m, n)``."""
    h: np.ndarray
    """``(m,)``."""


def step_bounds(
    theta_ref: np.ndarray,
    step_lb: np.ndarray,
    step_ub: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray] | None,
) -> Bounds:
    """Bounds on Δθ: the step box intersected with the joint limits around ``theta_ref``.

    ``lb = max(Δθmin, min(lower − θ_ref, 0))``, ``ub = min(Δθmax, max(upper − θ_ref, 0))``:
    a reference already beyond a limit may move back but never further out, and Δθ = 0 is
    always inside the bounds.

    Args:
        theta_ref: the reference the step is added to, ``(n,)`` joint units.
        step_lb: Δθmin, ``(n,)`` (``-inf`` for none).
        step_ub: Δθmax, ``(n,)`` (``inf`` for none).
        limits: ``(lower, upper)`` absolute joint limits, each ``(n,)``, or None.
    """
    if limits is None:
        return Bounds(step_lb, step_ub)
    lower, upper = limits
    lb = np.maximum(step_lb, np.minimum(lower - theta_ref, 0.0))
    ub = np.minimum(step_ub, np.maximum(upper - theta_ref, 0.0))
    return Bounds(lb, ub)


def coupling_rows(A: np.ndarray, b: np.ndarray, theta_ref: np.ndarray) -> LinearInequality:
    """The absolute input coupling ``A (θ_ref + Δθ) <= b`` as rows on Δθ.

    ``G = A``, ``h = max(b − A θ_ref, 0)``: a reference already outside (the measured θ
    may lag the setpoint across the edge) may not get worse, and Δθ = 0 stays feasible.
    """
    return LinearInequality(A, np.maximum(b - A @ theta_ref, 0.0))


def check_coupling(
    coupling: tuple[np.ndarray | None, np.ndarray | None] | None, n: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Validated ``(A (m, n), b (m,))`` copies, or None for no coupling (or zero rows).

    Raises:
        ValueError: on shapes that do not match ``n`` or non-finite entries.
    """
    if coupling is None or coupling[0] is None or np.shape(coupling[0])[0] == 0:
        return None
    A, b = (
        np.atleast_2d(np.asarray(coupling[0], float)),
        np.atleast_1d(np.asarray(coupling[1], float)),
    )
    if A.shape[1] != n or b.shape != (A.shape[0],):
        raise ValueError(f"coupling A must be (m, {n}) and b (m,), got {A.shape}, {b.shape}")
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise ValueError("coupling A and b must be finite")
    return A.copy(), b.copy()


def stack(parts: Sequence[LinearInequality]) -> LinearInequality | None:
    """Stack inequalities row-wise; None when there are none."""
    parts = [p for p in parts if p.G.shape[0] > 0]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    return LinearInequality(np.vstack([p.G for p in parts]), np.concatenate([p.h for p in parts]))


@runtime_checkable
class FeatureConstraint(Protocol):
    """A constraint on the predicted features Γ + Ĵ Δθ, linearised each step."""

    def inequality(self, gamma: np.ndarray, J: np.ndarray) -> LinearInequality:
        """Rows of ``G Δθ <= h`` at the current features Γ ``(N,)`` and estimate Ĵ ``(N, n)``."""
        ...


def _feature_rows(
    C: np.ndarray, d: np.ndarray, gamma: np.ndarray, J: np.ndarray, relax: bool
) -> LinearInequality:
    h = d - C @ gamma
    if relax:
        h = np.maximum(h, 0.0)
    return LinearInequality(C @ J, h)


@dataclasses.dataclass(frozen=True)
class LinearFeatureConstraint:
    """``C (Γ + Ĵ Δθ) <= d`` for any feature function."""

    C: np.ndarray
    """``(m, N)``."""
    d: np.ndarray
    """``(m,)``, in Γ's units."""
    relax: bool = True
    """When already violated, only forbid getting worse (keeps Δθ = 0 feasible)."""

    def __post_init__(self) -> None:
        C, d = np.atleast_2d(np.asarray(self.C, float)), np.atleast_1d(np.asarray(self.d, float))
        if C.ndim != 2 or d.shape != (C.shape[0],):
            raise ValueError(f"C must be (m, N) and d (m,), got {C.shape} and {d.shape}")
        if not (np.isfinite(C).all() and np.isfinite(d).all()):
            raise ValueError("C and d must be finite")
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "d", d)

    def inequality(self, gamma: np.ndarray, J: np.ndarray) -> LinearInequality:
        """G = C Ĵ, h = d − C Γ (relaxed to >= 0 when ``relax``)."""
        if self.C.shape[1] != gamma.shape[0]:
            raise ValueError(f"C has {self.C.shape[1]} columns for N = {gamma.shape[0]} features")
        return _feature_rows(self.C, self.d, gamma, J, self.relax)


def _check_rect(rect: tuple[float, float, float, float]) -> None:
    if len(rect) != 4 or not np.isfinite(rect).all() or rect[0] >= rect[2] or rect[1] >= rect[3]:
        raise ValueError(f"rect must be finite (u_min, v_min, u_max, v_max) with min < max: {rect}")


def _point_selector(point: int, N: int) -> np.ndarray:
    """``(2, N)`` rows picking (u, v) of overlay point ``point`` out of Γ."""
    if not 0 <= 2 * point + 1 < N:
        raise ValueError(f"point {point} is not in an overlay Γ of dimension {N}")
    S = np.zeros((2, N))
    S[0, 2 * point] = S[1, 2 * point + 1] = 1.0
    return S


@dataclasses.dataclass(frozen=True)
class KeepInRect:
    """Keep overlay point ``point`` inside an image rectangle (shrunk by ``margin_px``)."""

    rect: tuple[float, float, float, float]
    """``(u_min, v_min, u_max, v_max)``, px."""
    point: int = 0
    """Index of the point in the overlay Γ = [u0, v0, u1, v1, ...]."""
    margin_px: float = 0.0
    """Distance kept from the edges, px."""

    def __post_init__(self) -> None:
        _check_rect(self.rect)

    def inequality(self, gamma: np.ndarray, J: np.ndarray) -> LinearInequality:
        """Four rows: u <= u_max − m, −u <= −(u_min + m), and the same for v."""
        S = _point_selector(self.point, gamma.shape[0])
        u0, v0, u1, v1 = self.rect
        m = self.margin_px
        C = np.vstack([S, -S])
        d = np.array([u1 - m, v1 - m, -(u0 + m), -(v0 + m)])
        return _feature_rows(C, d, gamma, J, relax=True)


@dataclasses.dataclass(frozen=True)
class NoGoRect:
    """Keep overlay point ``point`` out of an image rectangle (grown by ``margin_px``).

    Linearised each step as the half-plane beyond the rectangle's nearest side: the side
    with the largest signed outward distance of the point (the one it is farthest outside
    of, or, when inside, the one it is least deep behind).
    """

    rect: tuple[float, float, float, float]
    """``(u_min, v_min, u_max, v_max)``, px."""
    point: int = 0
    """Index of the point in the overlay Γ."""
    margin_px: float = 0.0
    """Clearance kept from the rectangle, px."""

    def __post_init__(self) -> None:
        _check_rect(self.rect)

    def inequality(self, gamma: np.ndarray, J: np.ndarray) -> LinearInequality:
        """One row ``c·(Γ + ĴΔθ) <= d`` for the nearest side."""
        S = _point_selector(self.point, gamma.shape[0])
        u, v = S @ gamma
        u0, v0, u1, v1 = self.rect
        m = self.margin_px
        # signed outward distance beyond each side: left, top, right, bottom
        outward = np.array([(u0 - m) - u, (v0 - m) - v, u - (u1 + m), v - (v1 + m)])
        side = int(np.argmax(outward))
        # beyond side k means: u <= u0 − m, v <= v0 − m, −u <= −(u1 + m), −v <= −(v1 + m)
        sign = 1.0 if side < 2 else -1.0
        c = sign * S[side % 2]
        d = np.array([[u0 - m, v0 - m, -(u1 + m), -(v1 + m)][side]])
        return _feature_rows(c[None, :], d, gamma, J, relax=True)
