r"""First-order low-pass filter, the paper's :math:`\dot x_f = -Λ (x_f - x)` in discrete form.

Holding ``x`` constant over one period ``dt`` the ODE has the exact solution

.. math:: x_f \leftarrow x_f + (1 - e^{-Λ\,dt})\,(x - x_f)

which is what :class:`LowPass` applies once per control call. The controller runs the joints
and the features through filters with the same gain, so that the filtered Δθ and ΔΓ that
feed the Broyden update are delayed alike.
"""

from __future__ import annotations

import math

import numpy as np


class LowPass:
    """Discrete first-order low-pass filter on a vector signal.

    The first sample after construction or :meth:`reset` initialises the state (no ramp
    from zero).
    """

    def __init__(self, rate: float, period_s: float) -> None:
        """Args:
        rate: Λ, 1/s (> 0; ``inf`` passes the signal through unfiltered).
        period_s: dt between calls, s (> 0).
        """
        if not rate > 0.0 or not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"LowPass needs rate > 0 1/s and period > 0 s, got {rate}, {period_s}")
        self._alpha = -math.expm1(-rate * period_s)
        self._x: np.ndarray | None = None

    @property
    def alpha(self) -> float:
        """Gain per call, 1 − exp(−Λ dt) in (0, 1]."""
        return self._alpha

    @property
    def value(self) -> np.ndarray | None:
        """Current filtered value (a copy), or None before the first sample."""
        return None if self._x is None else self._x.copy()

    def set_gain(self, rate: float, period_s: float) -> None:
        """Change Λ or dt and keep the filter state."""
        self._alpha = LowPass(rate, period_s).alpha

    def reset(self) -> None:
        """Forget the state; the next sample initialises it."""
        self._x = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Feed one sample, return the filtered value (a new array the caller may keep)."""
        if self._x is None:
            self._x = np.array(x, dtype=float)
        else:
            self._x = self._x + self._alpha * (x - self._x)
        return self._x
