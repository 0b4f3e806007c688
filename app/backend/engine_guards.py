"""Watchdogs of the session engine: each one decides, per control step, whether the data
are fit to act on, so that a bad frame or a stuck goal stops the arm instead of moving it.

* :class:`JumpGate`: a goal point that moves further in one control period than the robot
  can (a swapped marker, a frame of outliers) is implausible: the step holds and learns
  nothing; a jump that persists for ``confirm_frames`` consistent frames is accepted as the
  new position (something moved the robot, or the camera).
* :class:`LatencyWatch`: a frame much older than usual (relative to the arm's clock, so a
  constant clock offset or a steady pipeline delay does not count) is stale: hold.
* :class:`GapWatch`: how long something has been missing (camera frames, fresh arm
  feedback): an episode starts, is reported once, and ends.
* :class:`StallWatch`: no EDE progress over a window of active control steps spent with an
  input at its limit means the goal is unreachable
  (the closest reachable point of a goal beyond the workspace is on its boundary): report
  and hold rather than push forever. A stall inside the limits is a hard, slow phase
  (contact, slack, friction: the paper's singularity phases last over 400 steps) and
  control goes on; when the controller's own model predicts no way forward either, the
  controller (not the goal) is stuck and that is reported (:func:`at_boundary`,
  :func:`predicted_decrease`).

They hold no reference to the engine and do no I/O; ``engine_loop`` applies their verdicts.
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np


class JumpVerdict(NamedTuple):
    """What :meth:`JumpGate.check` decided for one frame."""

    ok: bool
    """True when the points may be used."""
    jump_px: float
    """Largest displacement of a goal point from the last accepted frame, px (0 at first)."""
    accepted_jump: bool
    """True when this frame ends a persistent jump (the new position is accepted)."""
    swapped: bool
    """True when a jumped goal point sits where another marker was: a tracker mix-up,
    never accepted however long it lasts."""


class JumpGate:
    """Reject goal points that jump further than ``max_jump_px`` in one control period.

    Args:
        max_jump_px: largest plausible displacement of any goal point between two
            consecutive accepted frames, px (<= 0: off).
        confirm_frames: consecutive frames within ``max_jump_px`` of each other (but away
            from the last accepted position) after which a jump is accepted.
    """

    def __init__(self, max_jump_px: float, confirm_frames: int) -> None:
        self.max_jump_px = float(max_jump_px)
        self.confirm_frames = int(confirm_frames)
        self.reset()

    def reset(self) -> None:
        """Forget the references (new estimate, new session, after a teleop move)."""
        self._ref: np.ndarray | None = None  # every marker, (M, 2) px; NaN where unknown
        self._candidate: np.ndarray | None = None
        self._count = 0

    @staticmethod
    def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Point-wise distances ``‖a_i − b_i‖`` of ``(K, 2)`` arrays, px."""
        return np.sqrt(np.sum((a - b) ** 2, axis=1))

    def _accept(self, points: np.ndarray) -> None:
        ref = points.copy() if self._ref is None else self._ref
        known = np.isfinite(points).all(axis=1)
        ref[known] = points[known]
        self._ref, self._candidate, self._count = ref, None, 0

    def _swapped(self, points: np.ndarray, goal: list[int], jumped: np.ndarray) -> bool:
        assert self._ref is not None
        others = [j for j in range(len(points)) if j not in goal]
        for i in np.asarray(goal)[jumped]:
            near = [np.linalg.norm(points[i] - self._ref[j]) <= self.max_jump_px for j in others]
            if any(near):
                return True
        return False

    def check(self, points: np.ndarray, goal: list[int]) -> JumpVerdict:
        """Judge one frame: every marker ``(M, 2)`` px, ``goal`` the indices the goal uses
        (all finite). Non-goal markers are only references for the swap test."""
        pts = np.array(points, dtype=float)
        if self.max_jump_px <= 0.0:
            return JumpVerdict(True, 0.0, False, False)
        if self._ref is None or not np.isfinite(self._ref[goal]).all():
            self._accept(pts)
            return JumpVerdict(True, 0.0, False, False)
        d = self._dist(pts[goal], self._ref[goal])
        jump = float(d.max())
        if jump <= self.max_jump_px:
            self._accept(pts)
            return JumpVerdict(True, jump, False, False)
        if self._swapped(pts, goal, d > self.max_jump_px):
            self._candidate, self._count = None, 0
            return JumpVerdict(False, jump, False, True)
        # away from the reference: count consistent frames at the new place
        cand = self._candidate
        if cand is not None and self._dist(pts[goal], cand[goal]).max() <= self.max_jump_px:
            self._count += 1
        else:
            self._count = 1
        self._candidate = pts
        if self._count >= self.confirm_frames:
            self._accept(pts)
            return JumpVerdict(True, jump, True, False)
        return JumpVerdict(False, jump, False, False)


class LatencyWatch:
    """Frames later than usual by more than ``max_extra_s`` are stale.

    The age of a frame is ``arm stamp − frame stamp``. The two clocks may differ by a
    constant (a camera with its own time base) and the pipeline has a steady delay, so only
    the excess over the median age of the last ``window`` frames counts: a sudden delay is
    caught, a lasting new latency becomes the usual one after ``window / 2`` frames. A
    median (not a minimum) ignores the too-young ages seen while the arm's own feedback
    lags.
    """

    def __init__(self, max_extra_s: float, window: int = 31) -> None:
        self.max_extra_s = float(max_extra_s)
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new estimate or session)."""
        self._ages: collections.deque[float] = collections.deque(maxlen=self.window)

    def check(self, age_s: float) -> float | None:
        """The extra latency, s, when the frame is stale; None when it may be used."""
        if self.max_extra_s <= 0.0 or not math.isfinite(age_s):
            return None
        usual = float(np.median(self._ages)) if len(self._ages) >= 5 else age_s
        self._ages.append(age_s)
        extra = age_s - usual
        return extra if extra > self.max_extra_s else None


class GapWatch:
    """An episode of something missing: when it began and whether it was reported."""

    def __init__(self) -> None:
        self.since_s: float | None = None
        """Session time at which the episode began (None: nothing missing)."""
        self.steps = 0
        """Control steps in the current episode."""
        self.reported = False
        """True once the episode was reported (report once per episode)."""

    def missing(self, now_s: float) -> float:
        """One more step with the thing missing; returns the episode's duration, s."""
        if self.since_s is None:
            self.since_s, self.steps, self.reported = now_s, 0, False
        self.steps += 1
        return now_s - self.since_s

    def back(self) -> bool:
        """The thing is back; True when the ended episode had been reported."""
        was = self.since_s is not None and self.reported
        self.since_s, self.steps, self.reported = None, 0, False
        return was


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
        """At least half of the steps since the last progress were spent at a limit (a
        controller re-probing at the boundary steps off it and back)."""
        return self.steps > 0 and self.boundary_steps >= 0.5 * self.steps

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


def at_boundary(step_max: np.ndarray | None, lb: np.ndarray | None, ub: np.ndarray | None) -> bool:
    """An input within one step of its limit: the limits cut the step box (the bounds
    ``lb, ub`` on Δθ are narrower than ``±step_max``). The arm's coupling (the cm3's cable
    pair) is no such boundary: along its edge the tip reaches the same places."""
    if lb is None or ub is None or step_max is None:
        return False
    step = np.asarray(step_max, float)
    return bool((ub < step * (1.0 - 1e-9)).any() or (lb > -step * (1.0 - 1e-9)).any())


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
        at the boundary (:func:`at_boundary`)."""
        if self.window_steps <= 0 or not math.isfinite(ede):
            return self._verdict()
        if ede < self._best * (1.0 - self.progress):
            self._best, self._steps, self._predicted, self._boundary = ede, 0, 0.0, 0
        else:
            self._steps += 1
            self._predicted += max(predicted, 0.0) if math.isfinite(predicted) else 0.0
            self._boundary += bool(boundary)
        return self._verdict()
