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
* :class:`CameraWatch`: in real time, tells a camera that is lost (its reads come back
  empty) or hung (no read completes) from one that is only slow (a loaded machine: reads
  take longer but each brings a frame).
* :class:`StallWatch`: no EDE progress over a window of active control steps means the goal
  is unreachable (a wall, a joint limit, a target outside the workspace): report and hold
  rather than push forever.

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


class CameraWatch:
    """Counts the camera loop's reads: the evidence that tells a lost camera from a slow one.

    Wall time alone cannot: on a loaded machine the camera thread may wait a second for the
    CPU while the camera is fine. A lost camera answers, quickly and empty (``read()`` is
    None, or raises); a hung one never answers. So the camera is *lost* after
    ``ceil(timeout_s · rate_hz)`` empty reads in a row (``timeout_s`` of reads at the
    nominal rate) and *hung* when no read has completed for ``stall_s`` of wall time; slow
    reads that each bring a frame are neither. Written by the camera thread, read by the
    control thread (plain int/float stores: no lock needed).

    Args:
        timeout_s: camera time without a frame that counts as lost, s.
        rate_hz: the camera loop's nominal read rate, Hz.
        stall_s: wall time without any completed read that counts as hung, s.
    """

    def __init__(self, timeout_s: float, rate_hz: float, stall_s: float) -> None:
        self.rate_hz = float(rate_hz)
        self.max_empty = max(1, math.ceil(float(timeout_s) * self.rate_hz))
        self.stall_s = float(stall_s)
        self.reset()

    def reset(self, now_s: float | None = None) -> None:
        """Nothing missing (a new session, or autonomy restarts at ``now_s``)."""
        self.empty_reads = 0
        self.last_read_s = now_s

    def read(self, got_frame: bool, now_s: float) -> None:
        """The camera loop completed a read at ``now_s`` (monotonic s)."""
        self.empty_reads = 0 if got_frame else self.empty_reads + 1
        self.last_read_s = now_s

    def missing_s(self) -> float:
        """Camera time without a frame, s (empty reads at the nominal rate)."""
        return self.empty_reads / self.rate_hz

    def verdict(self, now_s: float) -> str | None:
        """``"lost"``, ``"hung"`` or None (only slow, or fine) at ``now_s``."""
        if self.empty_reads >= self.max_empty:
            return "lost"
        if self.last_read_s is not None and now_s - self.last_read_s > self.stall_s:
            return "hung"
        return None


class StallVerdict(NamedTuple):
    """What :meth:`StallWatch.update` decided."""

    stalled: bool
    """True when the window passed without enough progress."""
    best_ede: float
    """Best EDE since the last progress (or reset)."""
    steps: int
    """Active steps since the last progress."""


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
        self._steps = 0

    def update(self, ede: float) -> StallVerdict:
        """One active step with error ``ede`` (NaN steps do not count)."""
        if self.window_steps <= 0 or not math.isfinite(ede):
            return StallVerdict(False, self._best, self._steps)
        if ede < self._best * (1.0 - self.progress):
            self._best, self._steps = ede, 0
        else:
            self._steps += 1
        stalled = self._steps >= self.window_steps
        return StallVerdict(stalled, self._best, self._steps)
