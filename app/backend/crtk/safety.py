"""The bridge's command filter: what may be sent as ``servo_jp``, as pure functions.

The dVRK's ``servo_jp`` has no step check: a goal far from the measured position makes the PID
fault on its tracking-error tolerance. So every command is built here, in joint space (all
``N`` joints of ``measured_js``), as

.. math::

    q_c = \\operatorname{clip}\\big(\\operatorname{clip}(q^*, q_{lo}, q_{hi}),\\;
          B(q_{sp}) \\cap B(q_{last})\\big), \\qquad B(q) = [q - \\Delta, q + \\Delta]

with ``q*`` the requested joints (held joints equal to the setpoint), ``q_sp`` the latest
``setpoint_js``, ``q_last`` the previous command when it is recent enough that its echo may not
have arrived yet, and ``Δ`` the per-joint ``max_step``. Clipping against both boxes bounds the
step relative to whatever the PID is tracking at the moment the command lands. A joint whose
setpoint is already beyond a limit only moves back towards it, by at most ``Δ``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ServoPlan(NamedTuple):
    """The filtered command, or why nothing may be sent."""

    command: np.ndarray | None
    """``(N,)`` absolute joint goal to send, or None to hold (send nothing)."""
    limit_clipped: np.ndarray
    """``(N,) bool``: joints whose request lay outside ``[lower, upper]``."""
    step_clipped: np.ndarray
    """``(N,) bool``: joints whose step was cut to ``max_step``."""
    reason: str
    """Empty when ``command`` is set; otherwise why the bridge holds."""


def plan_servo(
    target: np.ndarray,
    setpoint: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    max_step: np.ndarray,
    last_sent: np.ndarray | None = None,
) -> ServoPlan:
    """Filter one absolute joint request (all arrays ``(N,)``, rad or m).

    Args:
        target: Requested joint positions ``q*``.
        setpoint: Latest ``setpoint_js`` of the arm.
        lower: Joint lower limits.
        upper: Joint upper limits.
        max_step: Largest allowed change per command, > 0.
        last_sent: The previous command if its echo may still be in flight, else None.

    Returns:
        The plan; ``command`` is None when the two step boxes do not overlap (the arm did not
        follow the previous command, so no step can be safe with respect to both).
    """
    wanted = np.clip(target, lower, upper)
    limit_clipped = wanted != target
    lo, hi = setpoint - max_step, setpoint + max_step
    if last_sent is not None:
        lo, hi = np.maximum(lo, last_sent - max_step), np.minimum(hi, last_sent + max_step)
        if np.any(lo > hi):
            return ServoPlan(
                None,
                limit_clipped,
                np.zeros_like(limit_clipped),
                "the setpoint lags the previous command by more than 2 x max_step",
            )
    command = np.clip(wanted, lo, hi)
    return ServoPlan(command, limit_clipped, command != wanted, "")


def tracking_excess(
    setpoint: np.ndarray, measured: np.ndarray, tolerance: np.ndarray, fraction: float
) -> np.ndarray:
    """``(N,) bool``: joints with ``|setpoint - measured| > fraction * tolerance``.

    The dVRK faults at ``fraction = 1``; the bridge stops streaming at a fraction of it.
    """
    return np.abs(setpoint - measured) > fraction * tolerance


def check_finite(q: np.ndarray, n: int, what: str = "servo_jp") -> np.ndarray:
    """``q`` as a float ``(n,)`` array; raises ValueError on a wrong shape, NaN or inf."""
    arr = np.asarray(q, dtype=float)
    if arr.shape != (n,):
        raise ValueError(
            f"{what}: expected {n} values (one per controlled input), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: non-finite value in {arr.tolist()}")
    return arr
