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
* the unreachable-goal check (:mod:`app.backend.engine.stall_watch`): report and hold a goal
  with no EDE progress at an input's limit.

These decide and do no I/O (as do the pure functions below them); :class:`Watchdogs` applies
their verdicts for the engine: hold, report once per episode, FAULT on timeout.
"""

from __future__ import annotations

import collections
import logging
import math
import time
from typing import Any, NamedTuple

import numpy as np

from app.backend.engine.context import EngineContext, rebase
from app.backend.engine.stall_watch import (
    STALL_STATUSES,
    StallWatch,
    limit_sides,
    predicted_decrease,
)
from app.backend.engine.telemetry import EngineState
from app.interfaces.arm import JointState
from app.interfaces.features import FeatureSample

log = logging.getLogger(__name__)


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


# ---------------------------------------------------------------- decisions on durations
def timed_out(now_s: float, since_s: float, timeout_s: float) -> bool:
    """True once more than ``timeout_s`` passed since ``since_s``."""
    return now_s - since_s > timeout_s


def feedback_fault_due(gap_s: float, timeout_s: float, fault_s: float) -> bool:
    """Stale feedback for ``gap_s`` beyond its ``timeout_s`` -> FAULT past ``fault_s``."""
    return gap_s + timeout_s > fault_s


def frame_gap_reportable(gap: GapWatch, duration_s: float, report_s: float) -> bool:
    """Report a camera gap once, from its second step on and after ``report_s``."""
    return duration_s >= report_s and gap.steps >= 2 and not gap.reported


# ---------------------------------------------------------------- the engine's watchdogs
class Watchdogs:
    """Stale arm feedback, unusable features, missing frames, unreachable goals."""

    def __init__(self, ctx: EngineContext) -> None:
        self.ctx = ctx
        self.reset()

    def reset(self) -> None:
        """Fresh watchdogs for a new session."""
        cfg, parts = self.ctx.config, self.ctx.parts
        width = parts.resolution[0] if parts.resolution else 320
        self.jump_gate = JumpGate(cfg.max_point_jump_px * width / 320.0, cfg.jump_confirm_frames)
        self.stall_watch = StallWatch(
            round(cfg.unreachable_window_s * cfg.control_hz), cfg.unreachable_progress
        )
        self.latency_watch = LatencyWatch(cfg.max_frame_latency_s)
        self.frame_gap = GapWatch()
        self.feedback_gap = GapWatch()
        self.camera_watch = CameraWatch(
            cfg.tracking_timeout_s, cfg.camera_hz, cfg.camera_stall_fault_s
        )
        self._guard_key: tuple[int, int] | None = None
        self._stall_key: tuple[int, int] | None = None

    def _hold_arm(self, why: str) -> None:
        with self.ctx.arm_lock:
            try:
                self.ctx.parts.arm.hold()
            except Exception as exc:  # noqa: BLE001 - the link may be what failed
                log.error("hold failed on %s: %s", why, exc)

    def feedback_stale(self, js: JointState, sp: JointState) -> bool:
        """True (hold) while the arm's feedback is older than ``feedback_timeout_s``; reported
        once per episode, FAULT past ``feedback_fault_s`` while running."""
        ctx, cfg = self.ctx, self.ctx.config
        if ctx.parts.lockstep:
            return False  # the engine itself advances the arm: its feedback is never late
        now = time.monotonic()
        age = now - min(js.received_s, sp.received_s)
        if age <= cfg.feedback_timeout_s:
            if self.feedback_gap.back():
                ctx.emit("arm", "arm feedback is fresh again: control resumes")
                rebase(ctx.session.controller)  # θ moved unseen: no Broyden update across the gap
            return False
        duration = self.feedback_gap.missing(now)
        if not self.feedback_gap.reported:
            self.feedback_gap.reported = True
            self._hold_arm("stale feedback")
            ctx.emit(
                "arm",
                f"arm feedback is {age * 1e3:.0f} ms old (limit "
                f"{cfg.feedback_timeout_s * 1e3:.0f} ms): holding",
                "warning",
                age_s=age,
            )
        if ctx.machine.active and feedback_fault_due(
            duration, cfg.feedback_timeout_s, cfg.feedback_fault_s
        ):
            ctx.fault(f"arm feedback stale for more than {cfg.feedback_fault_s:g} s")
        return True

    def autonomy_begins(self, restarted: bool) -> None:
        """Before an autonomy step: fresh timeouts when autonomy (re)starts, new references
        for a new estimate or a new session."""
        s = self.ctx.session
        if restarted:
            s.last_valid_t = s.last_valid_stamp = None
            self.frame_gap.back()
        key = (id(self.ctx.parts), id(s.controller))
        if key != self._guard_key:
            self._guard_key = key
            self.jump_gate.reset()
            self.latency_watch.reset()

    def frame_back(self) -> None:
        """A new frame arrived: end a reported gap."""
        if self.frame_gap.back():
            self.ctx.emit("tracking", "camera frames back: control resumes")

    def unfit(
        self, js: JointState, sample: FeatureSample, idx: list[int], valid: np.ndarray
    ) -> str:
        """Why features flagged valid are not fit to act on (late frame, implausible jump),
        or ``""``."""
        late = self.latency_watch.check(self.ctx.frame_age(sample, js.stamp_s))
        if late is not None:
            return f"camera frame {late * 1e3:.0f} ms later than usual"
        pts = sample.points[idx]
        if valid.all() and np.isfinite(pts).all():
            jump = self.jump_gate.check(sample.points, idx)
            if not jump.ok:
                what = "markers swapped" if jump.swapped else "outliers?"
                return f"implausible jump of {jump.jump_px:.0f} px ({what})"
            if jump.accepted_jump:
                self.ctx.emit(
                    "tracking",
                    f"goal points moved {jump.jump_px:.0f} px and stayed: "
                    "accepted as the new position",
                    "warning",
                    jump_px=jump.jump_px,
                )
        return ""

    def tracking_hold(self, idx: list[int], valid: np.ndarray, why: str, stamp_s: float) -> str:
        """Hold on unusable features: report once, FAULT after ``tracking_timeout_s`` of the
        frames' own time (``stamp_s`` is this frame's) without a usable one: frames that a
        loaded machine delivers late still count at the time they show."""
        ctx, s = self.ctx, self.ctx.session
        timeout = ctx.config.tracking_timeout_s
        lost = []
        if not why:
            names = ctx.parts.marker_names
            lost = [names[i] for i, ok in zip(idx, valid, strict=True) if not ok]
            why = f"markers: {', '.join(lost)}" if lost else "features not finite"
        if s.last_valid_stamp is None or not np.isfinite(stamp_s):
            s.last_valid_stamp = stamp_s
        if timed_out(stamp_s, s.last_valid_stamp, timeout):
            ctx.fault(f"tracking lost for more than {timeout:g} s ({why})", markers=lost)
        elif s.prev_status != "hold_invalid":
            ctx.emit(
                "tracking",
                f"tracking lost ({', '.join(lost) or why}): holding",
                "warning",
                markers=lost,
            )
        s.prev_status = "hold_invalid"
        return "hold_invalid"

    def no_frame(self) -> str:
        """Hold without a new frame (no command goes out this period); report a gap that
        lasts, FAULT on a lost or hung camera. Lockstep: one read per step, timed in sim
        time. Real time: judged on the camera loop's reads (:class:`CameraWatch`), not on
        wall time, so a camera thread waiting for the CPU is no fault."""
        ctx, cfg = self.ctx, self.ctx.config
        if ctx.parts.lockstep:
            return self._no_frame_lockstep()
        watch = self.camera_watch
        duration = self.frame_gap.missing(ctx.t_s)
        verdict = watch.verdict(time.monotonic())
        if verdict == "lost":
            ctx.fault(
                f"no camera frame for more than {cfg.tracking_timeout_s:g} s "
                f"({watch.empty_reads} reads in a row came back empty)"
            )
        elif verdict == "hung":
            ctx.fault(f"the camera has not answered for more than {cfg.camera_stall_fault_s:g} s")
        elif watch.missing_s() >= cfg.frame_gap_report_s and not self.frame_gap.reported:
            self.frame_gap.reported = True
            ctx.emit(
                "tracking",
                f"no new camera frame for {max(duration, watch.missing_s()):.2f} s: holding",
                "warning",
            )
        return "no_frame"

    def _no_frame_lockstep(self) -> str:
        ctx, s = self.ctx, self.ctx.session
        now, cfg = ctx.t_s, ctx.config
        duration = self.frame_gap.missing(now)
        if s.last_valid_t is None:
            s.last_valid_t = now
        if timed_out(now, s.last_valid_t, cfg.tracking_timeout_s):
            ctx.fault(f"no camera frame for more than {cfg.tracking_timeout_s:g} s")
        elif frame_gap_reportable(self.frame_gap, duration, cfg.frame_gap_report_s):
            self.frame_gap.reported = True
            ctx.emit("tracking", f"no new camera frame for {duration:.2f} s: holding", "warning")
        return "no_frame"

    def stalled(self, status: str, state: Any) -> bool:
        """Unreachable-goal check: no EDE progress over a window spent mostly at an input's
        limit -> report, hold, PAUSED; a stall inside the limits with no predicted way
        forward is reported as a stuck controller (no hold)."""
        ctx, s = self.ctx, self.ctx.session
        key = (id(s.goal), id(s.controller))
        if key != self._stall_key or ctx.machine.state is not EngineState.RUNNING:
            self._stall_key = key
            self.stall_watch.reset()
            return False
        if status not in STALL_STATUSES:
            return False
        predicted = predicted_decrease(state.J, state.error, np.asarray(state.last_dtheta))
        sides = limit_sides(ctx.controller_config.step_max, state.lb, state.ub)
        boundary = any(sides)  # the sides name the inputs in the report
        verdict = self.stall_watch.update(float(state.ede), predicted, boundary)
        if not verdict.stalled:
            return False
        window = ctx.config.unreachable_window_s
        if not verdict.at_boundary:
            if not verdict.no_way_forward:
                return False  # a slow phase inside the workspace (contact, slack): go on
            # inside the limits the goal may well be reachable: the estimate is what is stuck
            ctx.emit(
                "stalled",
                f"no EDE progress for {window:g} s (EDE {state.ede:.2f}) and the estimate"
                " predicts none, inside the joint limits: the controller is stuck, not the"
                " goal (re-probe, or set another goal)",
                "warning",
                ede=float(state.ede),
                best_ede=verdict.best_ede,
                window_s=window,
            )
            self.stall_watch.reset()
            return False
        at_limit = [
            {"input": name, "side": side}
            for name, side in zip(ctx.parts.arm.joint_names, sides, strict=False)  # [] if no bounds
            if side is not None
        ]
        pinned = ", ".join(f"{a['input']} at its {a['side']} limit" for a in at_limit)
        ctx.emit(
            "unreachable",
            f"no EDE progress for {window:g} s (EDE {state.ede:.2f}, best {verdict.best_ede:.2f})"
            + (f" with {pinned}" if pinned else "")
            + ": the goal looks unreachable from here; holding (Resume to try again, home the"
            " arm to come at it from the start pose, or set another goal)",
            "warning",
            ede=float(state.ede),
            best_ede=verdict.best_ede,
            window_s=window,
            at_limit=at_limit,
        )
        with ctx.arm_lock:
            ctx.parts.arm.hold()
        ctx.machine.to(EngineState.PAUSED)
        self._stall_key = None
        return True
