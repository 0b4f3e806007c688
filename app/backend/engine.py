"""The session engine: one control loop tying an arm, a feature source, the controller and
the phase detector, driven by commands from one thread-safe queue.

Every step (one control period):

1. apply the queued commands (:mod:`app.backend.engine_commands`);
2. measure: joint state, setpoint, operating state, arm events, features;
3. when RUNNING in autonomy: ``Δθ = controller.step(θ, v)`` and send the absolute
   ``servo_jp(setpoint + Δθ)``; in teleop: the pending jog, at most Δθmax per step;
4. label the phase, publish a :class:`StepRecord` to every sink;
5. lockstep only: advance the arm's clock by one period.

States mirror CRTK and the dVRK: DISABLED -> ENABLED -> HOMED -> RUNNING / PAUSED /
CONVERGED, and FAULT (arm fault, tracking lost beyond a timeout, repeated solver
failures, E-stop). E-stop holds at once, from the caller's thread, and needs Enable.
"""

from __future__ import annotations

import collections
import concurrent.futures
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from app.backend import commands as c
from app.backend.arbiter import Arbiter, ControlDenied
from app.backend.arm import ArmState, Steppable
from app.backend.engine_commands import CommandHandlers, CommandRejected
from app.backend.engine_config import EngineConfig
from app.backend.engine_guards import CameraWatch, GapWatch, JumpGate, LatencyWatch, StallWatch
from app.backend.engine_loop import ControlStep
from app.backend.goals import Goal
from app.backend.parts import PartsFactory, SessionParts
from app.backend.sources import FeatureSample
from app.backend.telemetry import EngineState, Phase, SessionEvent, StepRecord
from app.control.config import ControllerConfig
from app.control.phases import PhaseDetector

log = logging.getLogger(__name__)


class CommandResult(NamedTuple):
    """Outcome of one command."""

    ok: bool
    """True when the command was applied."""
    message: str
    """What happened, or why it was refused."""
    code: str = "ok"
    """``ok``; ``invalid`` (bad values), ``denied`` (another source holds control),
    ``conflict`` (not allowed in the current state), ``timeout`` or ``error``."""


class SessionEngine(CommandHandlers, ControlStep):
    """Runs one session; see the module docstring for the step sequence."""

    def __init__(
        self,
        parts: SessionParts,
        controller_config: ControllerConfig,
        config: EngineConfig | None = None,
        *,
        factory: PartsFactory | None = None,
        controller_factory: Callable[..., Any] | None = None,
    ) -> None:
        self.config = config or EngineConfig()
        self.parts = parts
        self.factory = factory
        self.controller_config = controller_config
        self.controller_factory = controller_factory
        self.arbiter = Arbiter()
        self.phase_detector = PhaseDetector()
        self.sinks: list[Any] = []
        # (command, its future, whether control ownership applies: not to the engine's own)
        self._queue: queue.Queue[tuple[c.Command, concurrent.futures.Future, bool]] = queue.Queue()
        self._arm_lock = threading.RLock()
        self._estop = threading.Event()
        self._events: collections.deque[SessionEvent] = collections.deque(
            maxlen=self.config.event_history
        )
        self._pending_events: list[SessionEvent] = []
        self._events_lock = threading.Lock()
        self._latest: StepRecord | None = None
        self._latest_sample: FeatureSample | None = None
        self._sample_lock = threading.Lock()
        # Viewers wait on this for the camera loop's next sample (wait_sample).
        self._sample_ready = threading.Condition(self._sample_lock)
        self._source_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._camera_thread: threading.Thread | None = None
        self._running = threading.Event()
        self._t0 = time.monotonic()
        self._loop_hz = 0.0
        self._last_tick: float | None = None
        self._reset_session_state()
        self.state = EngineState.DISABLED
        self._sync_state_from_arm()

    # ------------------------------------------------------------------ session state
    def _reset_session_state(self) -> None:
        """Per-session fields (also after ChooseSession)."""
        self.step_index = 0
        self.mode = "autonomy"
        self.goal: Goal | None = None
        self.waypoints: list[Goal] = []
        self.controller: Any = None
        self.phase = Phase.IDLE
        self.nogo: tuple[tuple[float, float, float, float], ...] = ()
        self._jog_remaining = np.zeros(len(self.parts.arm.joint_names))
        self._last_valid_t: float | None = None
        self._last_valid_stamp: float | None = None
        self._sample_age: tuple[int, float] | None = None  # (index, age at acquisition s)
        self._last_sample_index = -1
        self._prev_status = ""
        self._fault_reason = ""
        self._solver_fail_reported = False
        self._reset_guards()

    def _reset_guards(self) -> None:
        """Fresh watchdogs (:mod:`app.backend.engine_guards`) for a new session."""
        cfg = self.config
        width = self.parts.resolution[0] if self.parts.resolution else 320
        self.jump_gate = JumpGate(cfg.max_point_jump_px * width / 320.0, cfg.jump_confirm_frames)
        self.stall_watch = StallWatch(
            round(cfg.unreachable_window_s * cfg.control_hz), cfg.unreachable_progress
        )
        self.latency_watch = LatencyWatch(cfg.max_frame_latency_s)
        self.frame_gap = GapWatch()
        self.feedback_gap = GapWatch()
        self.camera_watch = CameraWatch(cfg.tracking_timeout_s, cfg.camera_hz,
                                        cfg.camera_stall_fault_s)  # fmt: skip
        self._guard_key: tuple[int, int] | None = None
        self._stall_key: tuple[int, int] | None = None
        self._autonomy_step = -2

    def _sync_state_from_arm(self) -> None:
        op = self.parts.arm.operating_state()
        if op.state is ArmState.FAULT:
            self.state = EngineState.FAULT
        elif op.state is ArmState.ENABLED:
            self.state = EngineState.HOMED if op.is_homed else EngineState.ENABLED
        else:
            self.state = EngineState.DISABLED

    @property
    def t_s(self) -> float:
        """Session time: sim time in lockstep, else monotonic seconds since start."""
        if self.parts.lockstep and self.parts.world is not None:
            return float(self.parts.world.sim_time_s)
        return time.monotonic() - self._t0

    @property
    def period_s(self) -> float:
        """Control period, s."""
        return 1.0 / self.config.control_hz

    @property
    def fault_reason(self) -> str:
        """Why the engine is in FAULT ("" otherwise)."""
        return self._fault_reason if self.state is EngineState.FAULT else ""

    @property
    def estopped(self) -> bool:
        """True after an E-stop until the next Enable."""
        return self._estop.is_set()

    @property
    def latest(self) -> StepRecord | None:
        """The newest step record."""
        return self._latest

    def latest_sample(self) -> FeatureSample | None:
        """The newest feature sample (with its frame), for viewers."""
        with self._sample_lock:
            return self._latest_sample

    def wait_sample(self, after: int | None, timeout_s: float) -> FeatureSample | None:
        """The newest sample once its index differs from ``after``; None after ``timeout_s``.

        The real-time camera loop wakes the waiters on every sample, so a viewer can push
        each camera frame exactly once; lockstep samples do not notify (poll those).
        """
        with self._sample_ready:
            self._sample_ready.wait_for(
                lambda: self._latest_sample is not None and self._latest_sample.index != after,
                max(0.0, timeout_s),
            )
            s = self._latest_sample
        return s if s is not None and s.index != after else None

    def recent_events(self, limit: int = 50) -> list[SessionEvent]:
        """The newest events, oldest first."""
        with self._events_lock:
            return list(self._events)[-limit:]

    # ------------------------------------------------------------------ events
    def emit(self, kind: str, message: str, level: str = "info", **data: Any) -> SessionEvent:
        """Record an event (it goes out with the next step record)."""
        ev = SessionEvent(self.step_index, self.t_s, kind, level, message, dict(data))
        with self._events_lock:
            self._events.append(ev)
            self._pending_events.append(ev)
        (log.warning if level != "info" else log.info)("%s: %s", kind, message)
        if kind == "recording" and level == "error" and self.config.pause_on_recording_error:
            self._pause_for(f"recording failed: {message}")
        return ev

    def _pause_for(self, reason: str) -> None:
        """Queue a Pause on behalf of the engine itself (any thread); refused unless running."""
        fut: concurrent.futures.Future[CommandResult] = concurrent.futures.Future()
        self._queue.put((c.Pause(source=f"engine: {reason}"), fut, False))

    def fault(self, reason: str, **data: Any) -> None:
        """Enter FAULT: hold the arm and say why."""
        with self._arm_lock:
            try:
                self.parts.arm.hold()
            except Exception as exc:  # noqa: BLE001 - a dead link must not hide the fault
                log.error("hold failed during fault: %s", exc)
        if self.state is not EngineState.FAULT:
            self.state = EngineState.FAULT
            self._fault_reason = reason
            self.emit("fault", reason, "error", **data)

    # ------------------------------------------------------------------ commands
    def submit(self, cmd: c.Command) -> concurrent.futures.Future[CommandResult]:
        """Queue a command; the returned future resolves once the loop applied it.

        Validation that needs no loop state (control ownership, pixel ranges, finite
        numbers) happens here, so a bad command is refused at once and changes nothing.
        E-stop is applied immediately in the caller's thread as well as queued.
        """
        fut: concurrent.futures.Future[CommandResult] = concurrent.futures.Future()
        try:
            self.arbiter.check(cmd)
            self.prevalidate(cmd)
        except ControlDenied as exc:
            fut.set_result(CommandResult(False, str(exc), "denied"))
            return fut
        except (CommandRejected, ValueError) as exc:
            fut.set_result(CommandResult(False, str(exc), "invalid"))
            return fut
        if isinstance(cmd, c.EStop):
            self._estop_now(cmd.source)
        self._queue.put((cmd, fut, True))
        return fut

    def submit_wait(self, cmd: c.Command, timeout_s: float = 5.0) -> CommandResult:
        """Submit and wait; in lockstep without a loop thread the command applies at once."""
        fut = self.submit(cmd)
        if fut.done():
            return fut.result()
        if self._thread is None:
            self._drain_commands()
        try:
            return fut.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError:
            return CommandResult(
                False, f"the engine did not answer within {timeout_s:g} s", "timeout"
            )

    def _estop_now(self, source: str) -> None:
        self._estop.set()
        with self._arm_lock:
            try:
                self.parts.arm.hold()
            except Exception as exc:  # noqa: BLE001
                log.error("hold failed on E-stop: %s", exc)
        self._jog_remaining[:] = 0.0

    def _drain_commands(self) -> None:
        while True:
            try:
                cmd, fut, owned = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                if owned:  # again: control may have changed hands since it was queued
                    self.arbiter.check(cmd)
                message = self.apply(cmd)
                result = CommandResult(True, message)
            except ControlDenied as exc:
                result = CommandResult(False, str(exc), "denied")
            except (CommandRejected, ValueError) as exc:
                result = CommandResult(False, str(exc), "conflict")
            except Exception as exc:  # noqa: BLE001 - a command must never kill the loop
                log.exception("command %r failed", cmd)
                result = CommandResult(False, f"{type(exc).__name__}: {exc}", "error")
            if not fut.done():
                fut.set_result(result)

    # ------------------------------------------------------------------ the step
    def step(self) -> StepRecord:
        """Run one control period (commands, measure, control, publish, advance)."""
        self._drain_commands()
        try:
            rec = self._step_inner()
        except Exception as exc:  # noqa: BLE001 - stop safely on any fault
            log.exception("control step failed")
            self.fault(f"internal error in the control step: {type(exc).__name__}: {exc}")
            rec = self._hold_record()
        self._publish(rec)
        self._advance()
        self.step_index += 1
        return rec

    def _advance(self) -> None:
        arm = self.parts.arm
        if self.parts.lockstep and isinstance(arm, Steppable):
            arm.advance(self.period_s)

    def _publish(self, rec: StepRecord) -> None:
        self._latest = rec
        for sink in list(self.sinks):
            try:
                sink.write(rec)
            except Exception as exc:  # noqa: BLE001 - a sink must not stop control
                log.error("sink %r failed: %s", sink, exc)

    # ------------------------------------------------------------------ real time
    def start_loop(self) -> None:
        """Run the control loop (and, in real time, the camera loop) in threads."""
        if self._thread is not None:
            return
        self._running.set()
        if not self.parts.lockstep:
            self._camera_thread = threading.Thread(
                target=self._camera_loop, name="ddpmi-camera", daemon=True
            )
            self._camera_thread.start()
        self._thread = threading.Thread(
            target=self._control_loop, name="ddpmi-control", daemon=True
        )
        self._thread.start()

    def stop_loop(self, timeout_s: float = 3.0) -> None:
        """Stop the loop threads (the arm is held)."""
        self._running.clear()
        for t in (self._thread, self._camera_thread):
            if t is not None:
                t.join(timeout=timeout_s)
        self._thread = self._camera_thread = None
        with self._arm_lock:
            try:
                self.parts.arm.hold()
            except Exception:  # noqa: BLE001
                pass

    def _control_loop(self) -> None:
        period = self.period_s
        deadline = time.monotonic()
        while self._running.is_set():
            self.step()
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # late (load, homing): a full period from now; catching up would burst
                deadline = time.monotonic() + period
                time.sleep(period)

    def _camera_loop(self) -> None:
        period = 1.0 / self.config.camera_hz
        deadline = time.monotonic()
        while self._running.is_set():
            asked_s = self._arm_clock()  # the arm's time when the frame is asked for
            try:
                with self._source_lock:
                    sample = self.parts.source.sample()
            except Exception as exc:  # noqa: BLE001 - a camera error is reported, not fatal here
                log.error("camera/tracker failed: %s", exc)
                sample = None
            self.camera_watch.read(sample is not None, time.monotonic())
            if sample is not None:
                with self._sample_ready:
                    self._latest_sample = sample
                    self._sample_age = (sample.index, asked_s - sample.stamp_s)
                    self._sample_ready.notify_all()
                for sink in list(self.sinks):
                    write_frame = getattr(sink, "write_frame", None)
                    if write_frame is not None:
                        try:
                            write_frame(sample)
                        except Exception as exc:  # noqa: BLE001
                            log.error("frame sink %r failed: %s", sink, exc)
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                deadline = time.monotonic()

    def _arm_clock(self) -> float:
        """The arm's clock now (its feedback stamp), s; NaN when it cannot be read."""
        try:
            return float(self.parts.arm.measured_js().stamp_s)
        except Exception:  # noqa: BLE001 - the feedback watchdog reports a dead arm
            return math.nan

    def frame_age(self, sample: FeatureSample, arm_stamp_s: float) -> float:
        """Age of ``sample``'s frame for the latency check, s: the arm's clock when the
        camera loop asked for it minus its stamp (what the camera and its link added);
        in lockstep, or for a sample of unknown origin, ``arm_stamp_s`` minus its stamp."""
        with self._sample_lock:
            known = self._sample_age
        if known is not None and known[0] == sample.index and math.isfinite(known[1]):
            return known[1]
        return arm_stamp_s - sample.stamp_s

    def close(self) -> None:
        """Stop threads, close sinks and parts; idempotent."""
        self.stop_loop()
        for sink in list(self.sinks):
            close = getattr(sink, "close", None)
            if close is not None:
                try:
                    close({"state": str(self.state), "steps": self.step_index})
                except Exception as exc:  # noqa: BLE001
                    log.error("closing sink %r failed: %s", sink, exc)
        self.sinks.clear()
        self.parts.close()
