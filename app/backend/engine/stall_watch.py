"""The unreachable-goal check of the session engine (:class:`StallWatch`).

No EDE progress over a window of active control steps spent with an input at its limit means
the goal looks unreachable from here (the closest reachable point of a goal beyond the
workspace is on its boundary; a goal reached from another configuration can also hold a local
step at a limit, docs/method.md): report and hold rather than push forever. A stall inside the
limits is a hard, slow phase (contact, slack, friction: the paper's singularity phases last
over 400 steps) and control goes on; when the controller's own model predicts no way forward
either, the controller (not the goal) is stuck and that is reported (:func:`limit_sides`,
:func:`predicted_decrease`).

Pure decisions, no I/O: :meth:`app.backend.engine.watchdogs.Watchdogs.stalled` applies them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

#: Controller statuses that count towards the unreachable-goal window.
STALL_STATUSES = ("ok", "probing", "solver_failed", "settling")


class StallVerdict(NamedTuple):
    """What :meth:`StallWatch.update` decided."""

    stalled: bool
    """True when the window passed without enough progress."""
    best_ede: float
    """Best EDE since the last progress (or reset)."""
    steps: int
    """Active steps since the last progress."""
    predicted: float = 0.0
    """Sum of the controller's predicted EDE decreases since the last progress (Γ units)."""
    boundary_steps: int = 0
    """Of those steps, how many had an input at its limit."""

    @property
    def at_boundary(self) -> bool:
        """At least a third of the steps since the last progress were spent at a limit (a
        controller re-probing at the boundary steps off it and back for each probe)."""
        return self.steps > 0 and 3 * self.boundary_steps >= self.steps

    @property
    def no_way_forward(self) -> bool:
        """The controller's own model predicts less than 5 % of the best EDE, summed over the
        steps since the last progress (the progress the window asked for)."""
        return self.predicted < self.best_ede * 0.05


def predicted_decrease(J: np.ndarray | None, e: np.ndarray | None, dtheta: np.ndarray) -> float:
    """EDE decrease the controller's model predicts for its step, ``‖e‖ − ‖e + Ĵ Δθ‖`` (0
    when there is no model or error; negative when it expects to get worse)."""
    if J is None or e is None or J.shape[1] != dtheta.shape[0] or not np.isfinite(J).all():
        return 0.0
    e = np.asarray(e, float)
    return float(np.linalg.norm(e) - np.linalg.norm(e + J @ dtheta))


def limit_sides(
    step_max: Sequence[float] | np.ndarray | None, lb: np.ndarray | None, ub: np.ndarray | None
) -> list[str | None]:
    """Per input, ``"upper"`` or ``"lower"`` when it is within one step of that limit (the
    limits cut the step box: the bounds ``lb, ub`` on Δθ are narrower than ``±step_max``),
    else None. The arm's coupling (the cm3's cable pair) is no such boundary: along its edge
    the tip reaches the same places."""
    if lb is None or ub is None or step_max is None:
        return []
    lo_, up_ = np.asarray(lb, float), np.asarray(ub, float)
    step = np.broadcast_to(np.asarray(step_max, float), lo_.shape) * (1.0 - 1e-9)
    return [
        "upper" if u < h else "lower" if lo > -h else None
        for lo, u, h in zip(lo_, up_, step, strict=True)
    ]


class StallWatch:
    """No relative EDE improvement of ``progress`` within ``window_steps`` active steps.

    Args:
        window_steps: active control steps allowed without progress (<= 0: off).
        progress: relative improvement of the best EDE that counts as progress (0.05 = 5 %).
    """

    def __init__(self, window_steps: int, progress: float) -> None:
        self.window_steps = int(window_steps)
        self.progress = float(progress)
        self.reset()

    def reset(self) -> None:
        """Start a new window (new goal, Start, Resume, a return from teleop or a hold)."""
        self._best = math.inf
        self._steps = self._boundary = 0
        self._predicted = 0.0

    def _verdict(self) -> StallVerdict:
        stalled = self.window_steps > 0 and self._steps >= self.window_steps
        return StallVerdict(stalled, self._best, self._steps, self._predicted, self._boundary)

    def update(self, ede: float, predicted: float = 0.0, boundary: bool = False) -> StallVerdict:
        """One active step with error ``ede`` (NaN steps do not count), the controller's
        predicted decrease for its step (:func:`predicted_decrease`) and whether an input is
        at the boundary (any of :func:`limit_sides`)."""
        if self.window_steps <= 0 or not math.isfinite(ede):
            return self._verdict()
        if ede < self._best * (1.0 - self.progress):
            self._best, self._steps, self._predicted, self._boundary = ede, 0, 0.0, 0
        else:
            self._steps += 1
            self._predicted += max(predicted, 0.0) if math.isfinite(predicted) else 0.0
            self._boundary += bool(boundary)
        return self._verdict()
