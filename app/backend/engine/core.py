"""The session engine: one control loop tying an arm, a feature source, the controller and
the phase detector, driven by commands from one thread-safe queue.

Every step (one control period):

1. apply the queued commands (:mod:`app.backend.engine.handlers`);
2. measure, decide and command (:mod:`app.backend.engine.loop`, judged by
   :mod:`app.backend.engine.watchdogs`, goals moved by :mod:`app.backend.engine.path_following`);
3. publish the :class:`StepRecord` to every sink;
4. lockstep only: advance the arm's clock by one period.

The states (:mod:`app.backend.engine.state`) mirror CRTK and the dVRK. E-stop holds at once,
from the caller's thread, and needs Enable.

Public API: :meth:`~SessionEngine.submit` / :meth:`~SessionEngine.submit_wait` (commands),
:meth:`~SessionEngine.snapshot` (one consistent read of the state), sinks
(:meth:`~SessionEngine.add_sink`, :meth:`~SessionEngine.report`), samples for viewers
(:meth:`~SessionEngine.latest_sample`, :meth:`~SessionEngine.wait_sample`), and the loop
(:meth:`~SessionEngine.step`, :meth:`~SessionEngine.start_loop`, :meth:`~SessionEngine.close`).
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.arbiter import Arbiter, ControlDenied
from app.backend.engine.config import EngineConfig
from app.backend.engine.context import SessionState
from app.backend.engine.events import EventLog
from app.backend.engine.goal_commands import GoalSetter
from app.backend.engine.handlers import CommandHandlers, CommandRejected
from app.backend.engine.loop import ControlStep
from app.backend.engine.parts import PartsFactory, SessionParts
from app.backend.engine.path_following import PathFollower
from app.backend.engine.realtime import RealTimeLoops
from app.backend.engine.samples import SampleBoard
from app.backend.engine.snapshot import EngineSnapshot
from app.backend.engine.state import StateMachine
from app.backend.engine.telemetry import EngineState, Phase, SessionEvent, StepRecord
from app.backend.engine.watchdogs import Watchdogs
from app.backend.goals.goal import Goal
from app.backend.goals.paths import TargetPath, TrackingStats
from app.control.config import ControllerConfig
from app.control.phases import PhaseDetector
from app.interfaces.arm import Steppable
from app.interfaces.features import FeatureSample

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


class StepSink(Protocol):
    """Takes every step record (recorders, loggers); optionally ``write_frame(sample)`` for
    every camera sample in real time and ``close(outcome)`` when the engine closes."""

    def write(self, rec: StepRecord) -> None:
        """One step (control thread): must not block for long."""
        ...


class SessionEngine:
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
        self.machine = StateMachine()
        self.arm_lock = threading.RLock()
        self._phase_detector = PhaseDetector()
        self._sinks: list[StepSink] = []
        # (command, its future, whether control ownership applies: not to the engine's own)
        self._queue: queue.Queue[tuple[c.Command, concurrent.futures.Future, bool]] = queue.Queue()
        # Age at acquisition of the camera loop's latest frames, s, by frame index: the
        # control thread may use a frame after the camera loop has read newer ones.
        self._sample_ages: collections.OrderedDict[tuple[int, int], float] = (
            collections.OrderedDict()
        )
        self._estop = threading.Event()
        self._events = EventLog(self.config.event_history)
        self._latest: StepRecord | None = None
        self.samples = SampleBoard()
        self.loops = RealTimeLoops(
            self.step, self.period_s, self._read_source, self._camera_sample, self.config.camera_hz
        )
        self._t0 = time.monotonic()
        self.session = SessionState(len(parts.arm.joint_names))
        self.path_follower = PathFollower(self)
        self.goals = GoalSetter(self, self.path_follower)
        self.watchdogs = Watchdogs(self)
        self.handlers = CommandHandlers(self, self.goals, self.path_follower)
        self.control = ControlStep(
            self, self.watchdogs, self.goals, self.path_follower, self._phase_detector
        )
        self._session_id = 0
        self.machine.follow_arm(parts.arm.operating_state())

    # ------------------------------------------------------------------ read-only views
    @property
    def state(self) -> EngineState:
        """The session state."""
        return self.machine.state

    @property
    def fault_reason(self) -> str:
        """Why the engine is in FAULT ("" otherwise)."""
        return self.machine.fault_reason

    @property
    def estopped(self) -> bool:
        """True after an E-stop until the next Enable."""
        return self._estop.is_set()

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
    def session_id(self) -> int:
        """Changes when the session is rebuilt (``ChooseSession`` swaps the parts)."""
        return self._session_id

    @property
    def latest(self) -> StepRecord | None:
        """The newest step record."""
        return self._latest

    @property
    def step_index(self) -> int:
        """Control steps of this session so far."""
        return self.session.step_index

    @property
    def mode(self) -> str:
        """``autonomy`` or ``teleop``."""
        return self.session.mode

    @property
    def goal(self) -> Goal | None:
        """The active goal."""
        return self.session.goal

    @property
    def waypoints(self) -> list[Goal]:
        """Goals still to visit after this one."""
        return list(self.session.waypoints)

    @property
    def controller(self) -> Any:
        """The controller (None until Start)."""
        return self.session.controller

    @property
    def phase(self) -> Phase:
        """The phase label of the latest step."""
        return self.session.phase

    @property
    def nogo(self) -> tuple[tuple[float, float, float, float], ...]:
        """The operator's no-go rectangles, px."""
        return self.session.nogo

    @property
    def path(self) -> TargetPath | None:
        """The path being followed, or None."""
        return self.path_follower.path

    @property
    def path_phase(self) -> str:
        """``none``, ``approach``, ``follow`` or ``done``."""
        return self.path_follower.phase

    @property
    def path_dynamic(self) -> bool:
        """True when the path is followed with velocity feed-forward."""
        return self.path_follower.dynamic

    @property
    def tracking(self) -> TrackingStats | None:
        """Tracking error of the simulator's true tip along the path."""
        return self.path_follower.tracking

    @property
    def tracking_measured(self) -> TrackingStats | None:
        """Tracking error of the measured tip along the path."""
        return self.path_follower.tracking_measured

    def path_dict(self) -> dict[str, Any] | None:
        """JSON-friendly path state (``ddpmi run --json``, the snapshot)."""
        return self.path_follower.as_dict()

    def snapshot(self, events: int = 20) -> EngineSnapshot:
        """One consistent read of everything an operator view shows (no arm call); the
        newest ``events`` events with it."""
        parts, follower = self.parts, self.path_follower
        source = parts.source
        return EngineSnapshot(
            state=self.state,
            mode=self.mode,
            phase=self.phase,
            estop=self.estopped,
            fault=self.fault_reason,
            holder=self.arbiter.holder,
            robot=parts.robot,
            scene=str(parts.scene),
            seed=int(parts.seed),
            arm_kind=parts.arm_kind,
            method=self.config.method,
            joint_names=tuple(parts.arm.joint_names),
            joint_limits=parts.arm.joint_limits,
            marker_names=tuple(parts.marker_names),
            roles=dict(parts.roles),
            resolution=(int(parts.resolution[0]), int(parts.resolution[1])),
            camera=parts.camera,
            tracker=parts.tracker,
            pickable=callable(getattr(source, "pick", None)),
            goal=self.goal,
            waypoints=tuple(self.waypoints),
            nogo=self.nogo,
            controller_config=self.controller_config,
            feedback=getattr(source, "kind", "camera"),
            point_dim=int(getattr(source, "point_dim", 2)),
            point_unit=getattr(source, "units", "px"),
            path=follower.path,
            path_phase=follower.phase,
            path_t_s=follower.t_s,
            path_dynamic=follower.dynamic,
            tracking=None if follower.tracking is None else follower.tracking.as_dict(),
            tracking_measured=(
                None if follower.tracking_measured is None else follower.tracking_measured.as_dict()
            ),
            world=parts.world,
            session_id=self.session_id,
            latest=self.latest,
            sample=self.latest_sample(),
            events=tuple(self.recent_events(events)) if events > 0 else (),
        )

    def latest_sample(self) -> FeatureSample | None:
        """The newest feature sample (with its frame), for viewers."""
        return self.samples.latest()

    def wait_sample(self, after: int | None, timeout_s: float) -> FeatureSample | None:
        """The newest sample once its index differs from ``after``; None after ``timeout_s``.

        The real-time camera loop wakes the waiters on every sample, so a viewer can push
        each camera frame exactly once; lockstep samples do not notify (poll those).
        """
        return self.samples.wait(after, timeout_s)

    def recent_events(self, limit: int = 50) -> list[SessionEvent]:
        """The newest events, oldest first."""
        return self._events.recent(limit)

    # ------------------------------------------------------------------ sinks and events
    def add_sink(self, sink: StepSink) -> None:
        """Publish every step record to ``sink`` (once, however often it is added)."""
        if sink not in self._sinks:
            self._sinks.append(sink)

    def remove_sink(self, sink: StepSink) -> None:
        """Stop publishing to ``sink`` (it is not closed)."""
        if sink in self._sinks:
            self._sinks.remove(sink)

    def report(self, kind: str, message: str, level: str = "info") -> SessionEvent:
        """An event from a sink or a watcher (e.g. ``recording``) into the session's log."""
        return self.emit(kind, message, level)

    def emit(self, kind: str, message: str, level: str = "info", **data: Any) -> SessionEvent:
        """Record an event (it goes out with the next step record)."""
        ev = SessionEvent(self.session.step_index, self.t_s, kind, level, message, dict(data))
        self._events.add(ev)
        (log.warning if level != "info" else log.info)("%s: %s", kind, message)
        if kind == "recording" and level == "error" and self.config.pause_on_recording_error:
            self._pause_for(f"recording failed: {message}")
        return ev

    def _pause_for(self, reason: str) -> None:
        """Queue a Pause on behalf of the engine itself (any thread); refused unless running."""
        fut: concurrent.futures.Future[CommandResult] = concurrent.futures.Future()
        self._queue.put((c.Pause(source=f"engine: {reason}"), fut, False))

    # ------------------------------------------------------------------ for the collaborators
    def fault(self, reason: str, **data: Any) -> None:
        """Enter FAULT: hold the arm and say why."""
        with self.arm_lock:
            try:
                self.parts.arm.hold()
            except Exception as exc:  # noqa: BLE001 - a dead link must not hide the fault
                log.error("hold failed during fault: %s", exc)
        if self.machine.fault(reason):
            self.emit("fault", reason, "error", **data)

    def hold(self) -> None:
        """Hold the arm and drop pending jogs."""
        with self.arm_lock:
            self.parts.arm.hold()
        self.session.jog_remaining[:] = 0.0

    def restart_estimate(self, goal: Goal) -> None:
        """A fresh controller for ``goal`` (Ĵ from Ĵ(0)), phases labelled from scratch."""
        self.session.controller = self._new_controller(goal)
        self._phase_detector.reset()

    def _new_controller(self, goal: Goal) -> Any:
        if self.controller_factory is not None:
            return self.controller_factory(self, goal)
        from app.backend.session.presets import limits_coupling
        from app.control.dynamic import DynamicDDPMIController

        # the static DD-PMI controller exactly, until a path sets a moving goal
        limits = self.parts.arm.joint_limits
        ctrl = DynamicDDPMIController(
            self.controller_config,
            goal.feature(),
            len(self.parts.arm.joint_names),
            limits=(np.asarray(limits.lower, float), np.asarray(limits.upper, float)),
            weights=None if goal.weights is None else np.asarray(goal.weights),
            coupling=limits_coupling(limits),
        )
        ctrl.set_goal(goal.gamma_d_array)
        return ctrl

    def estop_now(self) -> None:
        """Latch the E-stop and hold at once (any thread)."""
        self._estop.set()
        with self.arm_lock:
            try:
                self.parts.arm.hold()
            except Exception as exc:  # noqa: BLE001
                log.error("hold failed on E-stop: %s", exc)
        self.session.jog_remaining[:] = 0.0

    def clear_estop(self) -> None:
        """Release the E-stop latch (Enable)."""
        self._estop.clear()

    def replace_parts(self, parts: SessionParts) -> None:
        """Swap in a new session's parts; the old ones are closed, the session starts afresh."""
        old = self.parts
        with self.arm_lock, self.samples.source_lock, self.samples.lock:
            self.parts = parts
            self.samples.sample = None
            self._session_id += 1
        old.close()
        self.path_follower.clear()
        self.session = SessionState(len(parts.arm.joint_names))
        self.watchdogs.reset()
        self._phase_detector.reset()
        self.machine.follow_arm(parts.arm.operating_state())

    def preset_for(self, parts: SessionParts) -> None:
        """Another robot: its joints have other units and bounds, so take the method's preset."""
        from app.backend.session.presets import method_config

        try:
            cfg = method_config(
                self.config.method,
                parts.robot,
                len(parts.arm.joint_names),
                period_s=self.period_s,
            )
        except ValueError:
            return  # a method we have no preset for: keep what the operator set
        self.controller_config = cfg
        self.emit(
            "params",
            f"parameters: the {self.config.method} preset for {parts.robot}",
            config=dataclasses.asdict(cfg),
        )

    # ------------------------------------------------------------------ commands
    def submit(self, cmd: c.Command) -> concurrent.futures.Future[CommandResult]:
        """Queue a command; the returned future resolves once the loop applied it.

        Validation that needs no loop state (control ownership, pixel ranges, finite
        numbers) happens here, so a bad command is refused at once and changes nothing.
        E-stop is applied immediately in the caller's thread as well as queued, and so is
        freeing control when a source is gone.
        """
        fut: concurrent.futures.Future[CommandResult] = concurrent.futures.Future()
        try:
            self.arbiter.check(cmd)
            self.handlers.prevalidate(cmd)
        except ControlDenied as exc:
            fut.set_result(CommandResult(False, str(exc), "denied"))
            return fut
        except (CommandRejected, ValueError) as exc:
            fut.set_result(CommandResult(False, str(exc), "invalid"))
            return fut
        if isinstance(cmd, c.EStop):
            self.estop_now()
        elif isinstance(cmd, c.SourceGone):
            self.arbiter.forget(cmd.source)
        self._queue.put((cmd, fut, True))
        return fut

    def submit_wait(self, cmd: c.Command, timeout_s: float = 5.0) -> CommandResult:
        """Submit and wait; in lockstep without a loop thread the command applies at once."""
        fut = self.submit(cmd)
        if fut.done():
            return fut.result()
        if not self.loops.started:
            self._drain_commands()
        try:
            return fut.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError:
            return CommandResult(
                False, f"the engine did not answer within {timeout_s:g} s", "timeout"
            )

    def _drain_commands(self) -> None:
        while True:
            try:
                cmd, fut, owned = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                if owned:  # again: control may have changed hands since it was queued
                    self.arbiter.check(cmd)
                message = self.handlers.apply(cmd)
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
            rec = self.control.run(self._new_sample())
        except Exception as exc:  # noqa: BLE001 - stop safely on any fault
            log.exception("control step failed")
            self.fault(f"internal error in the control step: {type(exc).__name__}: {exc}")
            rec = self.control.hold_record()
        rec = dataclasses.replace(rec, events=self._events.take_pending())
        self._publish(rec)
        self._advance()
        self.session.step_index += 1
        return rec

    def _new_sample(self) -> FeatureSample | None:
        """The newest sample not used yet (None when no new frame arrived)."""
        if self.parts.lockstep:
            sample = self.parts.source.sample()
            self._camera_events()
            if sample is not None:
                self.samples.put(sample, notify=False)  # lockstep samples wake no viewer
        else:
            sample = self.latest_sample()
        s = self.session
        if sample is None or sample.index == s.last_sample_index:
            return None
        s.last_sample_index = sample.index
        return sample

    def _advance(self) -> None:
        arm = self.parts.arm
        if self.parts.lockstep and isinstance(arm, Steppable):
            arm.advance(self.period_s)

    def _publish(self, rec: StepRecord) -> None:
        self._latest = rec
        for sink in list(self._sinks):
            try:
                sink.write(rec)
            except Exception as exc:  # noqa: BLE001 - a sink must not stop control
                log.error("sink %r failed: %s", sink, exc)

    # ------------------------------------------------------------------ real time
    def start_loop(self) -> None:
        """Run the control loop (and, in real time, the camera loop) in threads."""
        self.loops.start(camera=not self.parts.lockstep)

    def stop_loop(self, timeout_s: float = 3.0) -> None:
        """Stop the loop threads (the arm is held)."""
        self.loops.stop(timeout_s)
        with self.arm_lock:
            try:
                self.parts.arm.hold()
            except Exception:  # noqa: BLE001
                pass

    @property
    def loop_alive(self) -> bool:
        """True while the control-loop thread runs."""
        return self.loops.alive

    def _read_source(self) -> FeatureSample | None:
        """One read of the camera loop, counted for :class:`CameraWatch`; the frame's age is
        taken against the arm's clock just before the read (see :meth:`frame_age`)."""
        asked_s = self._arm_clock()
        try:
            with self.samples.source_lock:
                sample = self.parts.source.sample()
        except Exception:
            self.watchdogs.camera_watch.read(False, time.monotonic())
            raise
        self.watchdogs.camera_watch.read(sample is not None, time.monotonic())
        self._camera_events()
        if sample is not None:
            self._remember_age((id(self.parts.source), sample.index), asked_s - sample.stamp_s)
        return sample

    def _camera_events(self) -> None:
        """Pass a camera's own events (lost, reconnected, end of file) to the event log."""
        drain = getattr(self.parts.source, "drain_events", None)
        if drain is None:
            return
        for ev in drain():
            self.emit("camera", ev.message, ev.level)

    def _arm_clock(self) -> float:
        """The arm's clock now (its feedback stamp), s; NaN when it cannot be read."""
        try:
            return float(self.parts.arm.measured_js().stamp_s)
        except Exception:  # noqa: BLE001 - the feedback watchdog reports a dead arm
            return math.nan

    def frame_age(self, sample: FeatureSample, arm_stamp_s: float) -> float:
        """Age of ``sample``'s frame for the latency check, s: the arm's clock when the
        camera loop asked for it minus its stamp (what the camera and its link added, not
        our own rendering, tracking and scheduling); in lockstep, or for a sample of unknown
        origin, ``arm_stamp_s`` minus its stamp."""
        known = self._sample_ages.get((id(self.parts.source), sample.index))
        if known is not None and math.isfinite(known):
            return known
        return arm_stamp_s - sample.stamp_s

    def _remember_age(self, key: tuple[int, int], age_s: float, keep: int = 64) -> None:
        """Keep the age at acquisition of the last ``keep`` frames (camera thread only;
        the control thread's ``get`` of one entry needs no lock). ``key`` is the source's
        id and the frame index: a new source may count its frames from 0 again."""
        ages = self._sample_ages
        ages[key] = age_s
        while len(ages) > keep:
            ages.popitem(last=False)

    def _camera_sample(self, sample: FeatureSample) -> None:
        """A sample of the camera loop: publish it, wake the viewers, feed the frame sinks."""
        self.samples.put(sample, notify=True)
        for sink in list(self._sinks):
            write_frame = getattr(sink, "write_frame", None)
            if write_frame is not None:
                try:
                    write_frame(sample)
                except Exception as exc:  # noqa: BLE001
                    log.error("frame sink %r failed: %s", sink, exc)

    def close(self) -> None:
        """Stop threads, close sinks and parts; idempotent."""
        self.stop_loop()
        for sink in list(self._sinks):
            close = getattr(sink, "close", None)
            if close is not None:
                try:
                    close({"state": str(self.state), "steps": self.session.step_index})
                except Exception as exc:  # noqa: BLE001
                    log.error("closing sink %r failed: %s", sink, exc)
        self._sinks.clear()
        self.parts.close()
