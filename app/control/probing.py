r"""Exploratory probing: measure Ĵ column by column with small one-joint moves.

For each joint ``i`` the prober issues, one controller call at a time::

    push +s e_i → settle (k calls, zero step) → measure, return −s e_i → settle (k calls)

and then measures the returned state as the next joint's baseline. Without return moves
(``return_moves=False``: half the calls) the column is the forward difference alone and the
next joint starts from the displaced state. With the baseline
``(θ0, Γ0)``, the displaced state ``(θ+, Γ+)`` and the returned state ``(θ1, Γ1)``, and the
*measured* joint changes ``a = θ+_i − θ0_i``, ``b = θ+_i − θ1_i``, the column is the least-
squares fit of both differences:

.. math:: Ĵ_{:,i} = \frac{a\,(Γ_+ - Γ_0) + b\,(Γ_+ - Γ_1)}{a^2 + b^2}

after removing from each ΔΓ what the joints measured before moved meanwhile (Ĵ_known Δθ;
a lagging robot may still be settling them).

It uses raw (unfiltered) signals measured after the settle calls, so the low-pass lag does
not bias it, and measured (not commanded) joint motion, so a robot that lags or stops short
still gives a consistent column. The sign of ``s`` keeps the move inside the step bounds
and the joint limits; a joint that cannot move, or did not move by ``min_motion``·δ, keeps
its prior column.
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np


class ProbeAction(NamedTuple):
    """What the prober asks for on one call."""

    dtheta: np.ndarray
    """Δθ to command this call, ``(n,)`` (zeros while settling or when done)."""
    done: bool
    """True once every column is measured; Δθ is then zero and normal control may run."""
    reason: str
    """Human-readable progress, e.g. ``"probe joint 2/3: push +0.08"``."""


class Prober:
    """The probing sequence as a small state machine (one :meth:`step` per control call)."""

    def __init__(
        self,
        prior: np.ndarray,
        deltas: np.ndarray,
        settle_calls: int,
        min_motion: float,
        *,
        return_moves: bool = True,
        move_calls: int = 1,
    ) -> None:
        """Args:
        prior: Ĵ used for columns that cannot be probed, ``(N, n)``.
        deltas: |δ_i| per joint, ``(n,)`` joint units (> 0).
        settle_calls: zero-motion calls between a move and its measurement (>= 0).
        min_motion: fraction of δ_i a joint must move for its column to be measured.
        return_moves: move each joint back (both differences fit its column); False: the
            forward difference only, and the next joint starts from the displaced state.
        move_calls: calls each move (and return) lasts, δ_i each (>= 1): a move of
            ``move_calls`` δ_i, as large a signal against the pixel noise as that many step
            bounds give, where one step bound moves a feature less than the noise.
        """
        self._J = np.array(prior, dtype=float)
        self._deltas = np.asarray(deltas, dtype=float)
        self._settle = int(settle_calls)
        self._return = bool(return_moves)
        self._moves = max(1, int(move_calls))
        self._more = 0  # calls left in the current move
        self._min_motion = float(min_motion)
        self._n = self._J.shape[1]
        self._measured = np.zeros(self._n)  # 1 for the columns probing has measured
        self._joint = 0
        self._phase = "push"
        self._wait = 0
        self._s = 0.0
        self._base: tuple[np.ndarray, np.ndarray] | None = None
        self._out: tuple[np.ndarray, np.ndarray] | None = None
        self.notes: list[str] = []
        """Columns that kept their prior, and why."""

    @property
    def jacobian(self) -> np.ndarray:
        """Ĵ measured so far (prior columns where not yet measured), ``(N, n)``; a copy."""
        return self._J.copy()

    @property
    def joint(self) -> int:
        """Index of the joint being probed (n when done)."""
        return self._joint

    def _finish_column(
        self, theta: np.ndarray, gamma: np.ndarray, *, forward_only: bool = False
    ) -> None:
        i = self._joint
        (t0, g0), (tp, gp) = self._base, self._out  # type: ignore[misc]
        a, b = tp[i] - t0[i], 0.0 if forward_only else tp[i] - theta[i]
        if max(abs(a), abs(b)) < self._min_motion * abs(self._s):
            self.notes.append(f"joint {i} moved {a:.3g}/{b:.3g} of {self._s:.3g}: prior kept")
        else:
            # remove what the joints probed before still contributed (a lagging robot is
            # still settling them): ΔΓ − Ĵ_known Δθ_others
            known = self._J * self._measured
            fwd = (gp - g0) - known @ (tp - t0)
            bwd = (gp - gamma) - known @ (tp - theta)
            self._J[:, i] = (a * fwd + b * bwd) / (a * a + b * b)
            self._measured[i] = 1.0
        self._joint += 1
        self._base = self._out = None

    def _choose_move(self, lb: np.ndarray, ub: np.ndarray) -> float:
        i, d = self._joint, self._deltas[self._joint]
        if ub[i] >= d:
            return float(d)
        if -lb[i] >= d:
            return float(-d)
        return float(ub[i]) if ub[i] >= -lb[i] else float(lb[i])

    def step(
        self, theta: np.ndarray, gamma: np.ndarray, lb: np.ndarray, ub: np.ndarray
    ) -> ProbeAction:
        """Advance by one control call.

        Args:
            theta: measured raw θ, ``(n,)``.
            gamma: raw Γ from the raw feature points, ``(N,)``.
            lb: current lower bounds on Δθ (step box ∩ limits), ``(n,)``.
            ub: current upper bounds on Δθ, ``(n,)``.
        """
        zero = np.zeros(self._n)
        if self._more > 0:  # the current move (push or return) goes on
            self._more -= 1
            zero[self._joint] = self._s if self._phase == "settle_out" else -self._s
            return ProbeAction(zero, False, f"probe joint {self._joint + 1}/{self._n}: move")
        if self._phase in ("settle_out", "settle_back"):
            if self._wait <= 0:  # no settle calls: go on at once
                self._phase = "measure" if self._phase == "settle_out" else "push"
                return self.step(theta, gamma, lb, ub)
            self._wait -= 1
            if self._wait <= 0:
                self._phase = "measure" if self._phase == "settle_out" else "push"
            return ProbeAction(zero, False, f"probe joint {self._joint + 1}/{self._n}: settle")
        if self._phase == "measure" and not self._return:
            self._out = (theta.copy(), gamma.copy())
            self._finish_column(theta, gamma, forward_only=True)
            self._phase = "push"
            return self.step(theta, gamma, lb, ub)
        if self._phase == "measure":
            self._out = (theta.copy(), gamma.copy())
            self._phase = "settle_back"  # then the move's further calls and the settle calls
            self._wait = self._settle
            self._more = self._moves - 1
            zero[self._joint] = -self._s
            return ProbeAction(zero, False, f"probe joint {self._joint + 1}/{self._n}: return")
        # push: close the previous column with the returned state, then move the next joint
        if self._out is not None:
            self._finish_column(theta, gamma)
        while self._joint < self._n:
            s = self._choose_move(lb, ub)
            if abs(s) >= max(self._min_motion * self._deltas[self._joint], 1e-300):
                break
            self.notes.append(f"joint {self._joint} cannot move within its bounds: prior kept")
            self._joint += 1
        if self._joint >= self._n:
            return ProbeAction(
                zero, True, "probe done" + (f" ({'; '.join(self.notes)})" if self.notes else "")
            )
        self._s = s
        self._base = (theta.copy(), gamma.copy())
        self._phase = "settle_out"  # then the move's further calls and the settle calls
        self._wait = self._settle
        self._more = self._moves - 1
        zero[self._joint] = s
        return ProbeAction(zero, False, f"probe joint {self._joint + 1}/{self._n}: push {s:+.3g}")


class StallMonitor:
    """Flags a stall: the best EDE has not improved by ``improvement`` (relative) for
    ``window`` steps, and the EDE is not just noise around a floor.

    Comparing with the running best (not with the value K steps ago) keeps the damped
    overshoot that the low-pass lag causes from counting as a stall. A noisy feature (the
    radius of three nearly collinear points moves tens of px with 0.3 px of pixel noise)
    sets a lucky best that nothing beats for K steps although the loop is at its noise floor,
    where a new Ĵ cannot help: with ``noise_ratio`` r > 0 no stall is flagged while the window's
    smallest EDE is within r standard deviations of the window's EDE, min(e_K) <= r·std(e_K).
    """

    def __init__(self, window: int, improvement: float, noise_ratio: float = 0.0) -> None:
        """Args:
        window: K, control steps (>= 2).
        improvement: required relative improvement of the best EDE, e.g. 0.01.
        noise_ratio: r >= 0 (0: no noise check).
        """
        self._window = int(window)
        self._keep = 1.0 - float(improvement)
        self._ratio = float(noise_ratio)
        self.reset()

    def reset(self) -> None:
        """Forget the history (after a goal change, a probe, convergence)."""
        self._best = math.inf
        self._since = 0
        self._recent: collections.deque[float] = collections.deque(maxlen=self._window)

    def _noise_floor(self) -> bool:
        """The window's EDE is noise around its floor: min <= r·std."""
        if self._ratio <= 0.0 or len(self._recent) < 2:
            return False
        e = np.asarray(self._recent)
        return float(e.min()) <= self._ratio * float(e.std())

    def update(self, ede: float) -> bool:
        """Record this step's EDE; True (and a fresh history) once K steps passed without a
        new best below (1 − improvement)·best (and not at the noise floor)."""
        if self._ratio > 0.0:  # the window is only needed for the noise check
            self._recent.append(ede)
        if ede < self._keep * self._best:
            self._best, self._since = ede, 0
            return False
        self._since += 1
        if self._since >= self._window:
            if self._noise_floor():
                self._since = 0  # look again after another window
                return False
            self.reset()
            return True
        return False
