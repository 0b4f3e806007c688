"""The measurement-and-control part of one engine step (a mixin of ``SessionEngine``)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app.backend.arm import ArmState, JointState
from app.backend.engine_watch import ACTIVE, Watchdogs
from app.backend.sources import FeatureSample
from app.backend.telemetry import EngineState, Phase, StepRecord
from app.control.phases import CONTACT, CONVERGED, CONVERGING, LEARNING

_PHASES = {LEARNING: Phase.LEARNING, CONVERGING: Phase.CONVERGING, CONTACT: Phase.CONTACT,
           CONVERGED: Phase.CONVERGED}  # fmt: skip

__all__ = ["ACTIVE", "ControlStep"]


class ControlStep(Watchdogs):
    """``_step_inner``: measure, decide, command; used by :class:`SessionEngine`."""

    # ---------------------------------------------------------------- measurement
    def _measure(self) -> tuple[JointState, JointState, Any]:
        arm = self.parts.arm
        with self._arm_lock:
            js = arm.measured_js()
            sp = arm.setpoint_js()
            op = arm.operating_state()
            arm_events = arm.drain_events()
        for ev in arm_events:
            self.emit("arm", ev.message, ev.level)
        if op.state is ArmState.FAULT and self.state is not EngineState.FAULT:
            self.fault("arm FAULT: " + (arm_events[-1].message if arm_events else "reported"))
        elif op.state is ArmState.DISABLED and self.state not in (
            EngineState.DISABLED,
            EngineState.FAULT,
        ):
            self.state = EngineState.DISABLED
            self.emit("state", "arm disabled", "warning")
        return js, sp, op

    def _new_sample(self) -> FeatureSample | None:
        """The newest sample not used yet (None when no new frame arrived)."""
        if self.parts.lockstep:
            sample = self.parts.source.sample()
            if sample is not None:
                with self._sample_lock:
                    self._latest_sample = sample
        else:
            sample = self.latest_sample()
        if sample is None or sample.index == self._last_sample_index:
            return None
        self._last_sample_index = sample.index
        return sample

    # ---------------------------------------------------------------- the step
    def _step_inner(self) -> StepRecord:
        now = time.monotonic()
        if self._last_tick is not None:
            dt = now - self._last_tick
            if dt > 0:
                hz = 1.0 / dt
                self._loop_hz = hz if self._loop_hz == 0 else 0.9 * self._loop_hz + 0.1 * hz
        self._last_tick = now

        js, sp, op = self._measure()
        sample = self._new_sample()
        contact = self.parts.world.contact() if self.parts.world is not None else None
        n = len(js.position)
        dtheta = np.zeros(n)
        status = "hold"
        updated = False
        sent = False

        if self._feedback_stale(js, sp):
            status = "stale_feedback"  # no command, no controller call: nothing is learnt
        elif self.state in ACTIVE and not self.estopped:
            if self.mode == "autonomy":
                dtheta, status, updated = self._autonomy(js, sp, sample)
            else:
                dtheta, status = self._teleop(sp)
            if np.any(dtheta != 0.0) and self.state in ACTIVE:
                sent, dtheta = self._send(sp.position, dtheta)
        elif self.state in (EngineState.HOMED, EngineState.PAUSED) and not self.estopped:
            if self.mode == "teleop" and np.any(self._jog_remaining != 0.0):
                dtheta, status = self._teleop(sp)
                if np.any(dtheta != 0.0):
                    sent, dtheta = self._send(sp.position, dtheta)
        # clip again: ref + (clipped − ref) may round one ulp past the limit
        theta_cmd = (
            self.parts.arm.joint_limits.clip(sp.position + dtheta) if sent else sp.position.copy()
        )
        return self._record(js, sp, sample, theta_cmd, dtheta, status, updated, contact)

    def _send(self, ref: np.ndarray, dtheta: np.ndarray) -> tuple[bool, np.ndarray]:
        """Stream ``ref + Δθ`` clipped to the arm's limits; returns (sent, the Δθ really
        commanded): zeros when the arm refused or E-stop hit, the clipped step at a limit
        (so the record shows what was sent, never a command beyond a limit)."""
        q = ref + dtheta
        clipped = self.parts.arm.joint_limits.clip(q)
        if not np.array_equal(clipped, q):
            q, dtheta = clipped, clipped - ref
        with self._arm_lock:
            if self.estopped:
                return False, np.zeros_like(dtheta)
            try:
                self.parts.arm.servo_jp(q)
            except Exception as exc:  # noqa: BLE001 - any arm error stops control
                self.fault(f"servo_jp failed: {type(exc).__name__}: {exc}")
                return False, np.zeros_like(dtheta)
        return True, dtheta

    def _teleop(self, sp: JointState) -> tuple[np.ndarray, str]:
        """Consume the pending jog, at most Δθmax per step (smooth, no jump)."""
        step_max = np.asarray(self.controller_config.step_max or (np.inf,) * len(sp.position))
        d = np.clip(self._jog_remaining, -step_max, step_max)
        self._jog_remaining = self._jog_remaining - d
        self.jump_gate.reset()  # the operator moves the robot: its points may move freely
        return d, "teleop" if np.any(d != 0.0) else "hold"

    def _autonomy(self, js: JointState, sp: JointState, sample: FeatureSample | None):
        n = len(js.position)
        if self.goal is None or self.controller is None:
            return np.zeros(n), "no_goal", False
        if self._autonomy_step != self.step_index - 1:  # autonomy (re)starts: fresh timeouts
            self._last_valid_t = None
            self.frame_gap.back()
        self._autonomy_step = self.step_index
        key = (id(self.parts), id(self.controller))
        if key != self._guard_key:  # a new estimate, or a new session: new references
            self._guard_key = key
            self.jump_gate.reset()
            self.latency_watch.reset()
        if sample is None:
            return np.zeros(n), self._no_frame(), False
        if self.frame_gap.back():
            self.emit("tracking", "camera frames back: control resumes")
        idx = list(self.parts.roles[self.goal.role])
        pts = sample.points[idx]
        valid = np.array([sample.status[i].value == "ok" for i in idx], dtype=bool)
        why = ""  # why data flagged valid are not fit to act on
        late = self.latency_watch.check(js.stamp_s - sample.stamp_s)
        if late is not None:
            why = f"camera frame {late * 1e3:.0f} ms later than usual"
        elif valid.all() and np.isfinite(pts).all():
            jump = self.jump_gate.check(sample.points, idx)
            if not jump.ok:
                what = "markers swapped" if jump.swapped else "outliers?"
                why = f"implausible jump of {jump.jump_px:.0f} px ({what})"
            elif jump.accepted_jump:
                self.emit("tracking", f"goal points moved {jump.jump_px:.0f} px and stayed: "
                          "accepted as the new position", "warning", jump_px=jump.jump_px)  # fmt: skip
        if why:
            valid[:] = False  # the controller holds, re-bases and learns nothing
        prev = self.controller.state
        self._apply_nogo()
        out = self.controller.step(js.position, pts, valid=valid, theta_reference=sp.position)
        if out.status == "hold_invalid":
            return np.zeros(n), self._tracking_hold(idx, valid, why), False
        if self._prev_status == "hold_invalid":
            self.emit("tracking", "tracking back: control resumes")
        self._last_valid_t = self.t_s
        self._prev_status = out.status
        state = self.controller.state
        self._update_phase(prev, state, js.position, sample)
        if self._stalled(out.status, state):
            return np.zeros(n), "unreachable", False
        if out.status == "fault_solver":
            self.fault(f"repeated solver failures: {out.reason}")
            return np.zeros(n), out.status, False
        if out.status == "solver_failed":
            self.emit("solver", f"solver failed, holding: {out.reason}", "warning")
        updated = bool(state.last_update is not None and state.last_update.applied)
        if out.status == "converged":
            # ε holds for the filtered features; for a tip target converge only once the raw
            # pixel agrees too (the low-pass lags a moving tip). A radius from three noisy
            # points is too noisy for that (0.3 px noise is ~15 px of radius at 300 px).
            if self.goal.kind == "target":
                raw = self.goal.feature()(pts).gamma - self.goal.gamma_d_array
                if float(np.linalg.norm(raw)) > self.controller_config.eps:
                    return np.zeros(n), "settling", updated
            self._on_converged(state)
            return np.zeros(n), out.status, updated
        if self.state is EngineState.CONVERGED:
            resume = self.config.converged_resume_factor * self.controller_config.eps
            if state.ede <= resume:
                return np.zeros(n), "converged", updated
            self.state = EngineState.RUNNING
            self.emit("state", f"EDE {state.ede:.2f} grew past {resume:g}: control resumes")
        return np.asarray(out.dtheta, dtype=float), out.status, updated

    def _on_converged(self, state: Any) -> None:
        if self.state is EngineState.CONVERGED:
            return
        if self.waypoints:
            reached = self.goal.describe() if self.goal else ""
            self.goal = self.waypoints.pop(0)
            self.controller.set_goal(self.goal.gamma_d_array)
            self.emit("goal", f"reached {reached}; next waypoint: {self.goal.describe()}",
                      goal=self.goal.kind, gamma_d=list(self.goal.gamma_d))  # fmt: skip
            return
        self.state = EngineState.CONVERGED
        self.emit("converged", f"converged: EDE {state.ede:.2f} <= ε {self.controller_config.eps:g}",
                  ede=state.ede)  # fmt: skip

    def _apply_nogo(self) -> None:
        if not self.nogo or self.goal is None or self.goal.kind != "target":
            return
        from app.control.constraints import NoGoRect

        self.controller.set_feature_constraints([NoGoRect(rect=r) for r in self.nogo])

    def _update_phase(
        self, prev: Any, state: Any, theta: np.ndarray, sample: FeatureSample
    ) -> None:
        if prev.theta_f is None or state.theta_f is None or prev.gamma_f is None:
            return
        if prev.gamma_f.shape != state.gamma_f.shape:
            return
        dtheta_f = state.theta_f - prev.theta_f
        dgamma_f = state.gamma_f - prev.gamma_f
        pred = prev.J @ dtheta_f
        # the engine holds CONVERGED until EDE passes its resume threshold: so does the label
        converged = bool(state.converged) or self.state is EngineState.CONVERGED
        upd = self.phase_detector.update(
            dgamma=dgamma_f, prediction=pred, ymm=state.ymm, converged=converged,
            probing=bool(state.probing), theta=theta, points=sample.points,
            points_valid=np.array([s.value == "ok" for s in sample.status], dtype=bool),
        )  # fmt: skip
        phase = _PHASES[upd.phase]
        if phase is not self.phase:
            self.emit("phase", f"phase: {phase.value}", phase=phase.value)
            self.phase = phase

    # ---------------------------------------------------------------- the record
    def _record(self, js, sp, sample, theta_cmd, dtheta, status, updated, contact) -> StepRecord:
        ctrl = self.controller.state if self.controller is not None else None
        m = len(self.parts.marker_names)
        if sample is not None:
            points = np.asarray(sample.points, dtype=float).copy()
            valid = np.array([s.value == "ok" for s in sample.status], dtype=bool)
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
        gamma_d = self.goal.gamma_d_array if self.goal is not None else np.full(gamma.shape, np.nan)
        with self._events_lock:
            events, self._pending_events = tuple(self._pending_events), []
        world = self.parts.world
        return StepRecord(
            step=self.step_index,
            t_s=self.t_s,
            wall_time_s=time.time(),
            state=self.state,
            phase=self.phase,
            mode=self.mode if self.state in ACTIVE or self.mode == "teleop" else "idle",
            goal_kind=self.goal.kind if self.goal is not None else "none",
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
            loop_hz=self._loop_hz,
            frame=frame,
            true_points=None if world is None else np.asarray(world.true_points(), dtype=float),
            contact_true=contact,
            events=events,
        )

    def _hold_record(self) -> StepRecord:
        arm = self.parts.arm
        try:
            js, sp = arm.measured_js(), arm.setpoint_js()
        except Exception:  # noqa: BLE001 - the arm may be gone; record zeros
            from app.backend.arm import JointState

            z = np.zeros(len(arm.joint_names))
            js = sp = JointState(tuple(arm.joint_names), z, 0.0, 0.0)
        n = len(js.position)
        return self._record(js, sp, None, sp.position.copy(), np.zeros(n), "fault", False, None)
