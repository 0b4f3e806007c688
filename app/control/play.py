r"""Taking up a drive's declared play at a reversal (backlash inverse).

A drive with play ``w`` (gear backlash, a cable's friction loop) passes its input θ to the
robot as ``y ← clip(y, θ − w/2, θ + w/2)``: after a reversal the first ``w`` of input motion
reaches nothing. The QP chooses the step Δy the robot should make (its model is Ĵ on y, and
its box bounds Δy); the command adds the input motion that crosses the play first:

.. math::

    g_i = \begin{cases} y_i + w_i/2 - θ_{ref,i} & Δy_i > 0 \\
                        θ_{ref,i} - (y_i - w_i/2) & Δy_i < 0 \end{cases}
    \qquad Δθ_i = Δy_i + \operatorname{sign}(Δy_i)\, f\, g_i ,

with ``y`` the play state at the reference, ``g ∈ [0, w]`` the input motion still inside
the play in the step's direction (0 while moving on in one direction: Δθ = Δy) and ``f``
the fraction taken up. Only inputs whose step is at least ``min_fraction`` of their box
take up play (a near-zero step of either sign would otherwise jump across the play and
back). The take-up is shortened (one factor α for all inputs) so that the joint limits and
the joint-space rows ``G θ-rows Δθ <= h`` still hold; the robot's motion is still Δy.
"""

from __future__ import annotations

import numpy as np


def play_gap(
    play: np.ndarray, theta_ref: np.ndarray, width: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Input motion inside the play, ``(up, down)``, each ``(n,)`` joint units in [0, w]:
    how far θ can rise (fall) from ``theta_ref`` before the play output ``play`` moves."""
    up = np.clip(play + width / 2 - theta_ref, 0.0, width)
    down = np.clip(theta_ref - (play - width / 2), 0.0, width)
    return up, down


def take_up_play(
    dy: np.ndarray,
    *,
    play: np.ndarray,
    theta_ref: np.ndarray,
    width: np.ndarray,
    fraction: float | np.ndarray,
    step_scale: np.ndarray,
    min_fraction: float = 0.75,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
) -> np.ndarray:
    """The command Δθ (``(n,)`` joint units) that moves the play output by ``dy``.

    Args:
        dy: the step the QP chose for the robot, ``(n,)`` joint units.
        play: the play output y at the reference (``(n,)``).
        theta_ref: the reference the step adds to, ``(n,)``.
        width: the declared play w per input, ``(n,)`` (0: none).
        fraction: f in [0, 1], the share of the gap taken up in this step (or one per input).
        step_scale: the step box Δθmax per input, ``(n,)`` (for ``min_fraction``).
        min_fraction: |Δy_i| / Δθmax_i below which input i takes up nothing.
        limits: absolute joint limits ``(lower, upper)``, or None.
        G, h: joint-space rows ``G Δθ <= h`` that Δy satisfies (the arm's coupling), or None.
    """
    up, down = play_gap(play, theta_ref, width)
    moving = np.abs(dy) >= min_fraction * step_scale
    extra = np.where(moving, np.where(dy > 0, up, -down), 0.0) * fraction
    if not extra.any():
        return dy
    alpha = 1.0
    if limits is not None:  # θ_ref + Δy + α·extra within [lower, upper] (Δy already is)
        lo, hi = limits
        room = np.where(extra > 0, hi - theta_ref - dy, lo - theta_ref - dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(extra != 0, room / extra, np.inf)
        alpha = min(alpha, float(np.min(np.maximum(ratio, 0.0))))
    if G is not None and h is not None and len(h):
        grow, slack = G @ extra, h - G @ dy
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(grow > 0, slack / grow, np.inf)
        alpha = min(alpha, float(np.min(np.maximum(ratio, 0.0))))
    return dy + alpha * extra


class TakeUpBrake:
    r"""Per-input take-up fractions that halve where the take-up overshoots.

    A take-up that crosses more than the drive's real play moves the robot by the excess at
    once; near a target the next step then reverses the input again, takes up the play the
    other way and overshoots back (the cm3 pressed on a soft plate: 0.27 mm of cable each way,
    the tip 12-18 px each way, for 1300 steps). The symptom is the reversal itself, where the
    target is within the feature motion of one play width, :math:`\mathrm{EDE} < \lVert
    Ĵ_{:,i}\rVert\, w_i` (farther out, reversals are the excitation's and the search's): a
    take-up opposite to input i's previous one within ``window`` steps halves i's fraction,
    :math:`f_i \leftarrow f_i / 2`, until the next goal; a take-up that crossed no more than
    the play is followed by motion in its own direction.
    """

    def __init__(self, n: int, window: int) -> None:
        self._n, self._window = n, window
        self.reset()

    def reset(self) -> None:
        """Full fractions again (a new goal)."""
        self._scale = np.ones(self._n)
        self._last_dir = np.zeros(self._n)
        self._last_step = np.full(self._n, -np.inf)

    def fractions(self, fraction: float) -> np.ndarray:
        """``(n,)``: the take-up fraction of each input, ``fraction`` times its scale."""
        return fraction * self._scale

    def record(self, step: int, extra: np.ndarray, near: np.ndarray) -> None:
        """Log the take-up ``extra`` (``(n,)``, command minus step) issued at ``step``;
        ``near`` (``(n,)`` bool): the target is within one play width of input i."""
        if self._window <= 0:
            return
        sign = np.sign(extra)
        taken = sign != 0.0
        recent = step - self._last_step <= self._window
        chatter = taken & near & (sign == -self._last_dir) & recent
        self._scale[chatter] *= 0.5
        self._last_dir[taken] = sign[taken]
        self._last_step[taken] = step
