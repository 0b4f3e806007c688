r"""The DD-PMI step: a constrained linear least-squares problem (paper eq. "optimmain").

.. math::

    Δθ^* = \arg\min_{Δθ}\ \|Ĵ Δθ + e\|^2 + λ\|Δθ\|^2
    \quad \text{s.t.}\quad G Δθ \le h,\quad lb \le Δθ \le ub

with ``e = Γ − Γd`` (so the requested feature change is ``−e``; in qpsolvers' terms
``R = Ĵ``, ``s = −e``) and the paper's ``A Δθ <= b`` passed as ``G, h``. As a QP:
``H = ĴᵀĴ + λI``, ``f = Ĵᵀe``.

Where that fails, both backends solve it once more in ``z = W⁻¹Δθ`` with ``W = diag(w)``,
``w_i = max(|lb_i|, |ub_i|)`` (each input in units of its own step bound; 1 where that is 0 or
infinite): the same problem, ``‖Ĵ W z + e‖² + λ‖W z‖²`` subject to ``G W z <= h`` and
``lb/w <= z <= ub/w``. The solvers' tolerances are absolute, and in joint units a tendon (step
bound 5e-5 m) beside a roll (0.02 rad) broke a cable-pair row by 1e-6 to 1e-5 m, a fifth of a
step, until the controller faulted (a 60-seed battery run, docs/method.md). Joint units stay
first because for N < n they pick a different minimiser (below): least metres of tendon
rather than least step bounds, which moves the roll less on a curvature goal, where the
60-seed battery measured it better (docs/method.md).

Backends: ``daqp`` calls ``daqp.solve`` directly (qpsolvers adds ~8 µs of conversion and
checks per call; tests verify the direct call against ``qpsolvers.solve_ls(solver="daqp")``
to 1e-6 where the minimiser is unique), ``piqp`` goes through ``qpsolvers.solve_ls``. For
N < n and λ = 0 the minimiser is not unique (DAQP regularises the Hessian itself, so it picks
one near the least norm in the units it solves in); backends then agree on the objective.

:func:`constrained_step` never raises: any failure returns a zero step with a reason.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any, NamedTuple

import daqp
import numpy as np

#: DAQP's proximal-point weight. Its default (-1e-6: regularise only when H is detected
#: singular) failed on 78 of 20 000 random steps with an ill-conditioned but non-singular
#: ĴᵀĴ (exitflag -2, cycling); forcing the proximal iterations failed on none, at the same
#: speed, with objectives within 7e-8 (relative) of the default's.
_DAQP_EPS_PROX = 1e-6
#: solver settings passed through qpsolvers: with PIQP's defaults (eps and duality-gap
#: tolerances 1e-8 / 1e-9) the step is up to ~5e-6 off the reference on damped problems
_SETTINGS: dict[str, dict[str, Any]] = {
    "piqp": {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "eps_duality_gap_abs": 1e-10,
        "eps_duality_gap_rel": 1e-10,
    }
}
#: tolerated violation of G Δθ <= h after the solve, relative to max(1, |h|)
_INEQ_TOL = 1e-6


class StepResult(NamedTuple):
    """Outcome of one constrained step."""

    dtheta: np.ndarray
    """Δθ, ``(n,)`` joint units; zeros unless ``status == "optimal"``."""
    status: str
    """``optimal``, ``infeasible`` (empty bounds), ``failed`` (the solver found no solution
    or returned an infeasible one), ``invalid_input`` (non-finite or badly shaped data) or
    ``error`` (the solver raised)."""
    reason: str
    """Human-readable explanation ("" when optimal)."""
    solve_time_s: float
    """Wall time spent in the solver, s."""


def _fail(n: int, status: str, reason: str, t: float = 0.0) -> StepResult:
    return StepResult(np.zeros(n), status, reason, t)


def _solve_daqp(
    J: np.ndarray,
    e: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    damping: float | np.ndarray,
) -> tuple[np.ndarray | None, str]:
    """DAQP on H = ĴᵀĴ + diag(λ), f = Ĵᵀe; simple bounds first, then the rows of G (±inf
    allowed). ``damping`` is λ, a scalar or one weight per variable (0: none)."""
    n = J.shape[1]
    H = np.dot(J.T, J)
    if not _zero(damping):
        H.flat[:: n + 1] += damping
    if G is None or h is None:  # given together (checked before)
        A, bu, bl = _no_rows(n), ub, lb
    else:  # rows of unit norm (solve_validated)
        A, bu = G, np.concatenate((ub, h))
        bl = np.concatenate((lb, _minus_inf(h.shape[0])))
    x, _, exitflag, _ = daqp.solve(H, np.dot(e, J), A, bu, bl, eps_prox=_DAQP_EPS_PROX)
    if exitflag < 0:
        return None, f"DAQP exitflag {exitflag}"
    return x, ""


def _zero(damping: float | np.ndarray) -> bool:
    """No damping: a scalar 0 (the hot path, without numpy's call overhead) or all zeros."""
    return damping == 0.0 if isinstance(damping, float) else not np.any(damping)


def step_units(lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """w_i = max(|lb_i|, |ub_i|), the step bound of input i in its joint units; 1 where that is
    0 (a frozen input) or infinite (an unbounded one), so ``z = Δθ / w`` is well defined."""
    w = np.maximum(np.abs(lb), np.abs(ub))
    return np.where(np.isfinite(w) & (w > 0.0), w, 1.0)


def unit_rows(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``G z <= h`` with each nonzero row scaled to unit norm (the same inequalities): the
    solvers' tolerances are absolute, and a row of norm 2e-3 (a coupling or feature row scaled
    by a small Ĵ entry) came back violated by 5e-5 (a Hypothesis case)."""
    norm = np.sqrt(np.einsum("ij,ij->i", G, G))
    scale = np.where(norm > 0.0, 1.0 / np.where(norm > 0.0, norm, 1.0), 1.0)
    return G * scale[:, None], h * scale


@functools.cache
def _no_rows(n: int) -> np.ndarray:
    return np.zeros((0, n))


@functools.cache
def _minus_inf(m: int) -> np.ndarray:
    a = np.full(m, -np.inf)
    a.flags.writeable = False
    return a


def _solve_qpsolvers(
    J: np.ndarray,
    e: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    damping: float | np.ndarray,
    solver: str,
) -> tuple[np.ndarray | None, str]:
    import qpsolvers

    R, s = J, -e
    if not _zero(damping):  # Tikhonov rows: ‖R x − s‖² gains Σ λ_i x_i²
        n = J.shape[1]
        R = np.vstack([J, np.diag(np.sqrt(np.broadcast_to(damping, (n,))))])
        s = np.concatenate([-e, np.zeros(n)])
    x = qpsolvers.solve_ls(R, s, G, h, lb=lb, ub=ub, solver=solver, **_SETTINGS.get(solver, {}))
    if x is None:
        return None, f"{solver} found no solution"
    return np.asarray(x, dtype=float), ""


def _check_inputs(
    J: np.ndarray,
    e: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
) -> str:
    N, n = J.shape if J.ndim == 2 else (-1, -1)
    if n < 1 or e.shape != (N,) or lb.shape != (n,) or ub.shape != (n,):
        return f"shape mismatch: J {J.shape}, e {e.shape}, lb {lb.shape}, ub {ub.shape}"
    if (G is None) != (h is None):
        return "G and h must be given together"
    finite = np.isfinite(J).all() and np.isfinite(e).all()
    if G is not None and h is not None:
        if G.ndim != 2 or G.shape[1] != n or h.shape != (G.shape[0],):
            return f"shape mismatch: G {G.shape}, h {h.shape} for n = {n}"
        finite = finite and np.isfinite(G).all() and not np.isnan(h).any()
    if not finite or np.isnan(lb).any() or np.isnan(ub).any():
        return "non-finite J, e, G or h (or NaN bounds)"
    return ""


def constrained_step(
    J: np.ndarray,
    e: np.ndarray,
    lb: np.ndarray | None,
    ub: np.ndarray | None,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
    *,
    backend: str = "daqp",
    damping: float = 0.0,
) -> StepResult:
    """Solve the DD-PMI step; never raises.

    Args:
        J: Ĵ, ``(N, n)``, px per joint unit.
        e: error Γ − Γd, ``(N,)``.
        lb: lower bounds on Δθ, ``(n,)`` joint units (``-inf`` allowed; None: unbounded).
        ub: upper bounds on Δθ, ``(n,)`` (``inf`` allowed; None: unbounded).
        G: inequality matrix ``(m, n)`` of G Δθ <= h (the paper's A Δθ <= b), or None.
        h: ``(m,)``, or None.
        backend: ``"daqp"`` (direct) or ``"piqp"`` (qpsolvers.solve_ls).
        damping: Tikhonov weight λ >= 0.

    Returns:
        :class:`StepResult`. A returned Δθ always satisfies ``lb <= Δθ <= ub`` exactly (it is
        clipped after the solve) and G Δθ <= h within 1e-6·max(1, |h|).
    """
    try:
        J = np.asarray(J, dtype=float)
        e = np.asarray(e, dtype=float)
        n = J.shape[1] if J.ndim == 2 else 0
        lb = np.full(n, -np.inf) if lb is None else np.asarray(lb, dtype=float)
        ub = np.full(n, np.inf) if ub is None else np.asarray(ub, dtype=float)
        G = None if G is None or np.shape(G)[0] == 0 else np.asarray(G, dtype=float)
        h = None if G is None else np.asarray(h, dtype=float)
    except (TypeError, ValueError, IndexError) as exc:
        return _fail(0, "invalid_input", f"bad step input: {exc}")
    problem = _check_inputs(J, e, lb, ub, G, h)
    if problem:
        return _fail(max(n, 0), "invalid_input", problem)
    if (lb > ub).any():
        i = int(np.argmax(lb > ub))
        return _fail(n, "infeasible", f"empty bounds on joint {i}: {lb[i]:.3g} > {ub[i]:.3g}")
    if not (damping >= 0.0 and np.isfinite(damping)):
        return _fail(n, "invalid_input", f"damping must be finite and >= 0, got {damping}")
    if backend not in ("daqp", "piqp"):
        return _fail(n, "invalid_input", f"unknown QP backend {backend!r} (daqp or piqp)")
    return solve_validated(J, e, lb, ub, G, h, backend, damping)


def solve_validated(
    J: np.ndarray,
    e: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    backend: str,
    damping: float,
) -> StepResult:
    """The hot path of :func:`constrained_step` for inputs already known to be well formed:
    float arrays of matching shapes, finite J, e and G, ``lb <= ub``, no NaN, ``G`` None or
    with at least one row. The controller guarantees this; everyone else should call
    :func:`constrained_step`. Never raises.

    Solved in joint units, and if that fails, once more in step-bound units (module
    docstring), the same problem.
    """
    problem = _Problem(J, e, lb, ub, G, h)
    res = _solve_in(problem, backend, damping, None)
    if res.status != "failed":
        return res
    w = step_units(lb, ub)
    if not (w != 1.0).any():
        return res
    again = _solve_in(problem, backend, damping, w)
    better = again if again.status == "optimal" else res
    return better._replace(solve_time_s=res.solve_time_s + again.solve_time_s)


class _Problem(NamedTuple):
    """The step's data in joint units: Ĵ, e, lb, ub, G, h (as :func:`solve_validated`)."""

    J: np.ndarray
    e: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray | None
    h: np.ndarray | None


def _solve_in(p: _Problem, backend: str, damping: float, w: np.ndarray | None) -> StepResult:
    """One solve in ``z = Δθ / w`` (``w`` None: joint units), its result in joint units."""
    J, e, lb, ub, G, h = p
    n = J.shape[1]
    if w is not None:
        J, lb_z, ub_z = J * w, lb / w, ub / w
        G_z = None if G is None else G * w
        lam: float | np.ndarray = damping * w * w if damping > 0.0 else 0.0  # λ‖W z‖²
    else:
        lb_z, ub_z, G_z, lam = lb, ub, G, damping
    G_z, h_z = (None, None) if G_z is None or h is None else unit_rows(G_z, h)
    t0 = time.perf_counter()
    try:
        if backend == "daqp":
            z, why = _solve_daqp(J, e, lb_z, ub_z, G_z, h_z, lam)
        else:
            z, why = _solve_qpsolvers(J, e, lb_z, ub_z, G_z, h_z, lam, backend)
    except Exception as exc:  # a solver bug must not take the control loop down
        return _fail(n, "error", f"{backend} raised {type(exc).__name__}: {exc}")
    t = time.perf_counter() - t0
    if z is None:
        return _fail(n, "failed", why, t)
    if z.shape != (n,) or not math.isfinite(np.dot(z, z)):
        return _fail(n, "failed", f"{backend} returned a non-finite step", t)
    x = z if w is None else z * w
    x = np.minimum(np.maximum(x, lb), ub)  # exact bounds: DAQP's primal tolerance is 1e-6
    if G is not None and h is not None:  # given together (checked above)
        viol = np.dot(G, x) - h
        if max(viol.tolist()) > _INEQ_TOL:
            tol = _INEQ_TOL * np.maximum(1.0, np.abs(np.where(np.isfinite(h), h, 0.0)))
            if (viol > tol).any():
                worst = float(viol.max())
                return _fail(n, "failed", f"{backend} step violates G Δθ <= h by {worst:.3g}", t)
    return StepResult(x, "optimal", "", t)
