"""The measurement-and-control part of one engine step.

:meth:`ControlStep.run`: measure (joint state, setpoint, operating state, arm events,
features); when RUNNING in autonomy ``Δθ = controller.step(θ, v)`` and the absolute
``servo_jp(setpoint + Δθ)``; in teleop the pending jog, at most Δθmax per step; then the
:class:`StepRecord`. The watchdogs (:mod:`app.backend.engine.watchdogs`) judge the data on the
way, path following (:mod:`app.backend.engine.path_following`) moves the goal.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from app.backend.engine.context import EngineContext
from app.backend.engine.goal_commands import GoalSetter
from app.backend.engine.path_following import PathFollower
from app.backend.engine.telemetry import EngineState, Phase, StepRecord
from app.backend.engine.watchdogs import Watchdogs
from app.control.constraints import NoGoRect
from app.control.phases import CONTACT, CONVERGED, CONVERGING, LEARNING, PhaseDetector
from app.interfaces.arm import (
    ArmJointStates,
    ArmState,
    JointState,
    OperatingState,
    PublishesAllJoints,
)
from app.interfaces.features import FeatureSample

_PHASES = {
    LEARNING: Phase.LEARNING,
    CONVERGING: Phase.CONVERGING,
    CONTACT: Phase.CONTACT,
    CONVERGED: Phase.CONVERGED,
}


class ControlStep:
    """One control period's measure, decide, command and record (see the module docstring)."""

    def __init__(
        self,
        ctx: EngineContext,
        watchdogs: Watchdogs,
        goals: GoalSetter,
        path: PathFollower,
        phase_detector: PhaseDetector,
    ) -> None:
        self.ctx = ctx
        self.watchdogs = watchdogs
        self.goals = goals
        self.path = path
        self.phase_detector = phase_detector
        self.loop_hz = 0.0
        """Measured control-loop rate (exponential average), Hz."""
        self._last_tick: float | None = None
        self._last_servo_s: float | None = None

    # ---------------------------------------------------------------- measurement
    def _measure(self) -> tuple[JointState, JointState, OperatingState]:
        ctx = self.ctx
        arm = ctx.parts.arm
        with ctx.arm_lock:
            js = arm.measured_js()
            sp = arm.setpoint_js()
            op = arm.operating_state()
            arm_events = arm.drain_events()
        for ev in arm_events:
            ctx.emit("arm", ev.message, ev.level)
        state = ctx.machine.state
        if op.state is ArmState.FAULT and state is not EngineState.FAULT:
            ctx.fault("arm FAULT: " + (arm_events[-1].message if arm_events else "reported"))
        elif op.state is ArmState.DISABLED and state not in (
            EngineState.DISABLED,
            EngineState.FAULT,
        ):
            ctx.machine.to(EngineState.DISABLED)
            ctx.emit("state", "arm disabled", "warning")
        return js, sp, op

    # ---------------------------------------------------------------- the step
    def run(self, sample: FeatureSample | None) -> StepRecord:
        """One step on the newest unused ``sample`` (None: no new frame); returns its record
        (without events: the engine adds them)."""
        ctx, s = self.ctx, self.ctx.session
        now = time.monotonic()
        if self._last_tick is not None:
            dt = now - self._last_tick
            if dt > 0:
                hz = 1.0 / dt
                self.loop_hz = hz if self.loop_hz == 0 else 0.9 * self.loop_hz + 0.1 * hz
        self._last_tick = now

        js, sp, _ = self._measure()
        contact = ctx.parts.world.contact() if ctx.parts.world is not None else None
        n = len(js.position)
        dtheta = np.zeros(n)
        status = "hold"
        updated = False
        sent = False

        if self.watchdogs.feedback_stale(js, sp):
            status = "stale_feedback"  # no command, no controller call: nothing is learnt
        elif ctx.machine.active and not ctx.estopped:
            if s.mode == "autonomy":
                dtheta, status, updated = self._autonomy(js, sp, sample)
            else:
                dtheta, status = self._teleop(sp)
            if np.any(dtheta != 0.0) and ctx.machine.active:
                sent, dtheta = self._send(sp.position, dtheta)
        elif ctx.machine.state in (EngineState.HOMED, EngineState.PAUSED) and not ctx.estopped:
            if s.mode == "teleop" and np.any(s.jog_remaining != 0.0):
                dtheta, status = self._teleop(sp)
                if np.any(dtheta != 0.0):
                    sent, dtheta = self._send(sp.position, dtheta)
        # clip again: ref + (clipped − ref) may round one ulp past the limit
        theta_cmd = (
            ctx.parts.arm.joint_limits.clip(sp.position + dtheta) if sent else sp.position.copy()
        )
        record = self.record(js, sp, sample, theta_cmd, dtheta, status, updated, contact)
        return dataclasses.replace(record, arm_joints=self._arm_joints(js, sp, theta_cmd, sent))

    def _arm_joints(
        self, js: JointState, sp: JointState, theta_cmd: np.ndarray, sent: bool
    ) -> ArmJointStates | None:
        """The arm's own joints this step: all of a PSM's (None before its first feedback),
        else the inputs themselves (the arm has no other joints)."""
        arm = self.ctx.parts.arm
        if not isinstance(arm, PublishesAllJoints):
            cmd = JointState(js.name, np.array(theta_cmd, float), time.time(), time.monotonic())
            return ArmJointStates(js, sp, cmd if sent else None)
        full = arm.all_joint_states()
        if full is None:
            return None
        servo: JointState | None = full.servo
        if servo is not None and (not sent or servo.received_s == self._last_servo_s):
            servo = None  # nothing went out this step (the bridge held or dropped it)
        if servo is not None:
            self._last_servo_s = servo.received_s
        return dataclasses.replace(full, servo=servo)

    def _send(self, ref: np.ndarray, dtheta: np.ndarray) -> tuple[bool, np.ndarray]:
        """Stream ``ref + Δθ`` clipped to the arm's limits; returns (sent, the Δθ really
        commanded): zeros when the arm refused or E-stop hit, the clipped step at a limit
        (so the record shows what was sent, never a command beyond a limit)."""
        ctx = self.ctx
        q = ref + dtheta
        clipped = ctx.parts.arm.joint_limits.clip(q)
        if not np.array_equal(clipped, q):
            q, dtheta = clipped, clipped - ref
        with ctx.arm_lock:
            if ctx.estopped:
                return False, np.zeros_like(dtheta)
            try:
                ctx.parts.arm.servo_jp(q)
            except Exception as exc:  # noqa: BLE001 - any arm error stops control
                ctx.fault(f"servo_jp failed: {type(exc).__name__}: {exc}")
                return False, np.zeros_like(dtheta)
        return True, dtheta

    def _teleop(self, sp: JointState) -> tuple[np.ndarray, str]:
        """Consume the pending jog, at most Δθmax per step (smooth, no jump)."""
        s = self.ctx.session
        bounds = self.ctx.controller_config.step_max or (np.inf,) * len(sp.position)
        step_max = np.asarray(bounds)
        d = np.clip(s.jog_remaining, -step_max, step_max)
        s.jog_remaining = s.jog_remaining - d
        self.watchdogs.jump_gate.reset()  # the operator moves the robot: its points may move freely
        return d, "teleop" if np.any(d != 0.0) else "hold"

    def _autonomy(
        self, js: JointState, sp: JointState, sample: FeatureSample | None
    ) -> tuple[np.ndarray, str, bool]:
        ctx, s, dogs = self.ctx, self.ctx.session, self.watchdogs
        self.goals.note_sample(sample)
        self.path.tick(sample)
        n = len(js.position)
        if s.goal is None or s.controller is None:
            return np.zeros(n), "no_goal", False
        dogs.autonomy_begins(restarted=s.autonomy_step != s.step_index - 1)
        s.autonomy_step = s.step_index
        if sample is None:
            return np.zeros(n), dogs.no_frame(), False
        dogs.frame_back()
        idx = list(ctx.parts.roles[s.goal.role])
        pts = sample.points[idx]
        valid = np.array([sample.status[i].value == "ok" for i in idx], dtype=bool)
        why = dogs.unfit(js, sample, idx, valid)  # why data flagged valid are not fit to act on
        if why:
            valid[:] = False  # the controller holds, re-bases and learns nothing
        prev = s.controller.state
        self._apply_nogo()
        out = s.controller.step(js.position, pts, valid=valid, theta_reference=sp.position)
        if out.status == "hold_invalid":
            return np.zeros(n), dogs.tracking_hold(idx, valid, why, sample.stamp_s), False
        if s.prev_status == "hold_invalid":
            ctx.emit("tracking", "tracking back: control resumes")
        s.last_valid_t, s.last_valid_stamp = ctx.t_s, sample.stamp_s
        s.prev_status = out.status
        state = s.controller.state
        self._update_phase(prev, state, js.position, sample)
        if dogs.stalled(out.status, state):
            return np.zeros(n), "unreachable", False
        if out.status == "fault_solver":
            ctx.fault(f"repeated solver failures: {out.reason}")
            return np.zeros(n), out.status, False
        if out.status == "solver_failed":
            ctx.emit("solver", f"solver failed, holding: {out.reason}", "warning")
        updated = bool(state.last_update is not None and state.last_update.applied)
        if out.status == "converged":
            # ε holds for the filtered features; for a tip target converge only once the raw
            # pixel agrees too (the low-pass lags a moving tip). A radius from three noisy
            # points is too noisy for that (0.3 px noise is ~15 px of radius at 300 px).
            if s.goal.kind == "target":
                raw = s.goal.feature()(pts).gamma - s.goal.gamma_d_array
                if float(np.linalg.norm(raw)) > ctx.controller_config.eps:
                    return np.zeros(n), "settling", updated
            self._on_converged(state)
            return np.zeros(n), out.status, updated
        if ctx.machine.state is EngineState.CONVERGED:
            resume = ctx.config.converged_resume_factor * ctx.controller_config.eps
            if state.ede <= resume:
                return np.zeros(n), "converged", updated
            ctx.machine.to(EngineState.RUNNING)
            ctx.emit("state", f"EDE {state.ede:.2f} grew past {resume:g}: control resumes")
        return np.asarray(out.dtheta, dtype=float), out.status, updated

    def _on_converged(self, state: Any) -> None:
        ctx, s = self.ctx, self.ctx.session
        if not self.goals.raw_tip_agrees():
            return  # the filtered features agree, the newest raw tip not yet: keep settling
        if self.path.on_converged(state.ede):
            return
        if ctx.machine.state is EngineState.CONVERGED:
            return
        if s.waypoints:
            reached = s.goal.describe() if s.goal else ""
            s.goal = goal = s.waypoints.pop(0)
            s.controller.set_goal(goal.gamma_d_array)
            ctx.emit(
                "goal",
                f"reached {reached}; next waypoint: {goal.describe()}",
                goal=goal.kind,
                gamma_d=list(goal.gamma_d),
            )
            return
        ctx.machine.to(EngineState.CONVERGED)
        ctx.emit(
            "converged",
            f"converged: EDE {state.ede:.2f} <= ε {ctx.controller_config.eps:g}",
            ede=state.ede,
        )

    def _apply_nogo(self) -> None:
        s = self.ctx.session
        if not s.nogo or s.goal is None or s.goal.kind != "target":
            return
        s.controller.set_feature_constraints([NoGoRect(rect=r) for r in s.nogo])

    def _update_phase(
        self, prev: Any, state: Any, theta: np.ndarray, sample: FeatureSample
    ) -> None:
        s = self.ctx.session
        if prev.theta_f is None or state.theta_f is None or prev.gamma_f is None:
            return
        if prev.gamma_f.shape != state.gamma_f.shape:
            return
        dtheta_f = state.theta_f - prev.theta_f
        dgamma_f = state.gamma_f - prev.gamma_f
        pred = prev.J @ dtheta_f
        # the engine holds CONVERGED until EDE passes its resume threshold: so does the label
        converged = bool(state.converged) or self.ctx.machine.state is EngineState.CONVERGED
        upd = self.phase_detector.update(
            dgamma=dgamma_f,
            prediction=pred,
            ymm=state.ymm,
            converged=converged,
            probing=bool(state.probing),
            theta=theta,
            points=sample.points,
            points_valid=np.array([st.value == "ok" for st in sample.status], dtype=bool),
            step_scale=_config_array(s.controller, "step_max"),
            backlash=_config_array(s.controller, "backlash"),
        )
        phase = _PHASES[upd.phase]
        if phase is not s.phase:
            self.ctx.emit("phase", f"phase: {phase.value}", phase=phase.value)
            s.phase = phase

    # ---------------------------------------------------------------- the record
    def record(
        self,
        js: JointState,
        sp: JointState,
        sample: FeatureSample | None,
        theta_cmd: np.ndarray,
        dtheta: np.ndarray,
        status: str,
        updated: bool,
        contact: Any,
    ) -> StepRecord:
        """The :class:`StepRecord` of this step."""
        ctx, s = self.ctx, self.ctx.session
        ctrl = s.controller.state if s.controller is not None else None
        m = len(ctx.parts.marker_names)
        if sample is not None:
            points = np.asarray(sample.points, dtype=float).copy()
            valid = np.array([st.value == "ok" for st in sample.status], dtype=bool)
            frame = sample.frame
        else:
            points = np.full((m, 2), np.nan)
            valid = np.zeros(m, dtype=bool)
            frame = None
        if ctrl is not None:
            jac, ymm_ = ctrl.J.copy(), float(ctrl.ymm)
            gamma = (
                ctrl.gamma_f.copy() if ctrl.gamma_f is not None else np.full(jac.shape[0], np.nan)
            )
            ede = float(ctrl.ede)
        else:
            jac, ymm_, gamma, ede = (
                np.zeros((0, len(js.position))),
                float("nan"),
                np.zeros(0),
                float("nan"),
            )
        goal = s.goal
        gamma_d = goal.gamma_d_array if goal is not None else np.full(gamma.shape, np.nan)
        world = ctx.parts.world
        state = ctx.machine.state
        return StepRecord(
            step=s.step_index,
            t_s=ctx.t_s,
            wall_time_s=time.time(),
            state=state,
            phase=s.phase,
            mode=s.mode if ctx.machine.active or s.mode == "teleop" else "idle",
            goal_kind=goal.kind if goal is not None else "none",
            theta=np.asarray(js.position, dtype=float).copy(),
            theta_ref=np.asarray(sp.position, dtype=float).copy(),
            theta_cmd=np.asarray(theta_cmd, dtype=float).copy(),
            dtheta=np.asarray(dtheta, dtype=float).copy(),
            points=points,
            points_valid=valid,
            gamma=gamma,
            gamma_d=gamma_d,
            ede=ede,
            ymm=ymm_,
            jacobian=jac,
            controller_status=status,
            jacobian_updated=updated,
            loop_hz=self.loop_hz,
            frame=frame,
            true_points=None if world is None else np.asarray(world.true_points(), dtype=float),
            contact_true=contact,
        )

    def hold_record(self) -> StepRecord:
        """The record of a step that failed: zeros, status ``fault``."""
        arm = self.ctx.parts.arm
        joints: ArmJointStates | None = None
        try:
            js, sp = arm.measured_js(), arm.setpoint_js()
            joints = self._arm_joints(js, sp, sp.position, sent=False)
        except Exception:  # noqa: BLE001 - the arm may be gone; record zeros
            z = np.zeros(len(arm.joint_names))
            js = sp = JointState(tuple(arm.joint_names), z, 0.0, 0.0)
        n = len(js.position)
        rec = self.record(js, sp, None, sp.position.copy(), np.zeros(n), "fault", False, None)
        return dataclasses.replace(rec, arm_joints=joints)


def _config_array(controller: Any, name: str) -> np.ndarray | None:
    """A per-input field of the controller's config (``step_max``: the phase monitor's input
    scale; ``backlash``: the drive's play), or None without one."""
    value = getattr(getattr(controller, "config", None), name, None)
    return None if value is None else np.asarray(value, dtype=float)
