"""``ddpmi replay --mode recompute``: run the recorded measurements through the controller
offline and check that it reproduces the recorded Δθ bit for bit.

The engine's controller lifecycle is rebuilt from the recorded events (their kinds and
data are the engine's, :mod:`app.backend.engine.handlers`): a controller is created on
Start from HOMED (or when none exists), on a goal of another kind and on a parameter change
of Ĵ(0); dropped on Stop, Enable and Disable; re-based on Resume and on the switch back to
autonomy; a goal of the same kind, a waypoint reached and other parameter changes are
applied in place. The controller is stepped exactly at the steps whose recorded status is
one of the controller's own (``ok``, ``probing``, ``converged``, ``hold_invalid``,
``solver_failed``, ``fault_solver``) or the engine's verdicts on a controller call
(``settling``, ``unreachable``), with the recorded θ, θ_ref, points and validity; the
controller is re-based where the engine reports fresh arm feedback after a gap.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from app.backend.engine.telemetry import EngineState, SessionEvent, StepRecord
from app.backend.recording.errors import RecordingError
from app.backend.recording.reader import Recording
from app.backend.recording.replay_records import step_records

#: Recorded statuses for which the engine called ``controller.step``.
STEPPED = (
    "ok",
    "probing",
    "converged",
    "hold_invalid",
    "solver_failed",
    "fault_solver",
    "settling",
    "unreachable",
)
#: Controller statuses after which the engine sends no increment.
ZERO_STEP = ("hold_invalid", "fault_solver")
#: Controller statuses the engine's unreachable-goal watch looks at.
STALL_CHECKED = ("ok", "probing", "solver_failed")
#: Goal kinds recompute rebuilds (the paper's overlay and curvature features).
PAPER_GOALS = ("target", "curvature", "radius")
#: Methods whose controller is :class:`app.control.controller.DDPMIController`.
DDPMI_METHODS = ("paper", "ddpmi")


class Divergence(NamedTuple):
    """Where the recomputation first differed from the recording."""

    step: int
    """Control step."""
    field: str
    """``"dtheta"`` or ``"status"``."""
    recorded: Any
    """The recorded value."""
    recomputed: Any
    """What the controller gives now."""


class RecomputeResult(NamedTuple):
    """Outcome of a recomputation."""

    steps_compared: int
    """Steps at which the controller was stepped and compared."""
    divergences: int
    """Steps that differ."""
    first: Divergence | None
    """The first difference, or None when everything matched."""


def controller_config(rec: Recording) -> Any:
    """The controller configuration recorded with the session."""
    from app.backend.session import presets as sc

    from_meta = getattr(sc, "controller_from_meta", None)  # the lead's helper, when present
    if from_meta is not None:
        return from_meta(rec.meta)
    try:
        return sc.config_from_dict(rec.meta.config["controller"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(
            f"{rec.mcap_path}: the recorded controller configuration cannot be rebuilt ({exc})"
        ) from exc


@dataclasses.dataclass
class _Replica:
    """The engine's controller-related state, driven by recorded events."""

    rec: Recording
    cfg: Any
    controller: Any = None
    goal: Any = None
    state: EngineState = EngineState.DISABLED
    nogo: tuple = ()

    def new_controller(self) -> Any:
        from app.control.controller import DDPMIController

        lim = self.rec.meta.config.get("joint_limits")
        limits = (
            None
            if lim is None
            else (np.asarray(lim["lower"], float), np.asarray(lim["upper"], float))
        )
        ctrl = DDPMIController(self.cfg, self.goal.feature(), self.rec.meta.n_joints, limits)
        ctrl.set_goal(self.goal.gamma_d_array)
        return ctrl

    def rebase(self) -> None:
        fn = getattr(self.controller, "rebase", None)
        if fn is not None:
            fn()

    def goal_event(self, ev: SessionEvent) -> None:
        from app.backend.goals.goal import Goal

        kind = ev.data["goal"]
        if kind not in PAPER_GOALS:
            raise RecordingError(
                f"recompute supports the paper's goals ({', '.join(PAPER_GOALS)}); step "
                f"{ev.step} of this session set a {kind!r} goal"
            )
        goal = Goal(
            kind,
            tuple(float(x) for x in ev.data["gamma_d"]),
            "tip" if kind == "target" else "curvature",
        )
        changed = self.goal is None or goal.kind != self.goal.kind
        self.goal = goal
        if self.controller is not None and not changed:
            self.controller.set_goal(goal.gamma_d_array)
        elif self.controller is not None:
            self.controller = self.new_controller()
        if self.state is EngineState.CONVERGED:
            self.state = EngineState.RUNNING

    def pre_step(self, ev: SessionEvent) -> None:
        """Apply one command-time event (before the step's control call)."""
        msg = ev.message
        if ev.kind == "goal" and not msg.startswith("reached"):
            self.goal_event(ev)
        elif ev.kind == "state":
            if msg.startswith("running towards"):
                if self.state is EngineState.HOMED or self.controller is None:
                    self.controller = self.new_controller()
                self.state = EngineState.RUNNING
            elif msg == "resumed":
                self.rebase()
                self.state = EngineState.RUNNING
            elif msg in ("stopped", "enabled", "disabled"):
                self.controller = None
                self.state = {
                    "stopped": EngineState.HOMED,
                    "enabled": EngineState.ENABLED,
                    "disabled": EngineState.DISABLED,
                }[msg]
            elif msg == "homed":
                self.state = EngineState.HOMED
        elif ev.kind == "mode" and msg == "mode: autonomy":
            self.rebase()
        elif ev.kind == "arm" and msg.startswith("arm feedback is fresh again"):
            self.rebase()  # θ moved unseen during the gap: no Broyden update across it
        elif ev.kind == "params" and "config" in ev.data:
            from app.backend.session.presets import config_from_dict

            cfg = config_from_dict(ev.data["config"])
            j0_changed = cfg.j0 != self.cfg.j0
            self.cfg = cfg
            if self.controller is not None:
                if j0_changed and self.goal is not None:
                    self.controller = self.new_controller()
                else:
                    self.controller.set_config(cfg)
        elif ev.kind == "nogo":
            self.nogo = tuple(tuple(r) for r in ev.data.get("rects", ()))
            if not self.nogo and self.controller is not None:
                self.controller.set_feature_constraints([])

    def control(self, r: StepRecord) -> tuple[np.ndarray, str]:
        """The engine's Δθ and status for step ``r`` from a fresh controller call."""
        n = self.rec.meta.n_joints
        if self.controller is None or self.goal is None:
            return np.zeros(n), "no_goal"
        idx = list(self.rec.meta.config["roles"][self.goal.role])
        if self.nogo and self.goal.kind == "target":
            from app.control.constraints import NoGoRect

            self.controller.set_feature_constraints([NoGoRect(rect=x) for x in self.nogo])
        valid = r.points_valid[idx]
        if r.controller_status == "hold_invalid":
            # the engine also withholds points flagged valid (late frame, implausible jump);
            # an all-false mask has the same effect on the controller as any false entry
            valid = np.zeros_like(valid)
        pts = r.points[idx]
        out = self.controller.step(r.theta, pts, valid=valid, theta_reference=r.theta_ref)
        if out.status in ZERO_STEP:
            return np.zeros(n), out.status
        if r.controller_status == "unreachable" and out.status in STALL_CHECKED:
            return np.zeros(n), "unreachable"  # the engine's EDE-progress watch held here
        if out.status == "converged":
            if self.goal.kind == "target":  # the engine also wants the raw tip within ε
                raw = self.goal.feature()(pts).gamma - self.goal.gamma_d_array
                if float(np.linalg.norm(raw)) > self.cfg.eps:
                    return np.zeros(n), "settling"
            return np.zeros(n), "converged"
        if self.state is EngineState.CONVERGED:
            eng = self.rec.meta.config.get("engine", {})
            resume = float(eng.get("converged_resume_factor", 2.0)) * self.cfg.eps
            if self.controller.state.ede <= resume:
                return np.zeros(n), "converged"
        return self._sent(r, np.asarray(out.dtheta, dtype=float)), out.status

    def _sent(self, r: StepRecord, dtheta: np.ndarray) -> np.ndarray:
        """The increment the engine records: clipped where θ_ref + Δθ leaves the limits."""
        lim = self.rec.meta.config.get("joint_limits")
        if lim is None:
            return dtheta
        q = r.theta_ref + dtheta
        clipped = np.clip(q, np.asarray(lim["lower"], float), np.asarray(lim["upper"], float))
        return dtheta if np.array_equal(clipped, q) else clipped - r.theta_ref


def _differs(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    if rtol == 0.0:
        return a.shape != b.shape or bool(np.any(a.view(np.uint64) != b.view(np.uint64)))
    return a.shape != b.shape or not np.allclose(a, b, rtol=rtol, atol=0.0)


def recompute(rec: Recording, *, rtol: float = 0.0) -> RecomputeResult:
    """Step a fresh controller through the recording and compare with the recorded Δθ.

    Raises:
        RecordingError: the method is not a DD-PMI controller, or its config is missing.
    """
    if rec.meta.method not in DDPMI_METHODS:
        raise RecordingError(
            f"recompute rebuilds the DD-PMI controller; this session used "
            f"method {rec.meta.method!r}"
        )
    if "roles" not in rec.meta.config:
        raise RecordingError(f"{rec.mcap_path}: the meta has no marker roles (config.roles)")
    rep = _Replica(rec, controller_config(rec))
    compared = bad = 0
    first: Divergence | None = None
    for r in step_records(rec, frames=False):
        post = []
        for ev in r.events:
            if ev.kind == "goal" and ev.message.startswith("reached"):
                post.append(ev)  # a waypoint reached: applied after the control call
            else:
                rep.pre_step(ev)
        if r.controller_status in STEPPED:
            dtheta, status = rep.control(r)
            compared += 1
            diff = None
            if status != r.controller_status:
                diff = Divergence(r.step, "status", r.controller_status, status)
            elif _differs(np.asarray(r.dtheta, float), dtheta, rtol):
                diff = Divergence(r.step, "dtheta", r.dtheta.tolist(), dtheta.tolist())
            if diff is not None:
                bad += 1
                first = first or diff
        for ev in post:
            rep.goal_event(ev)
        rep.state = r.state  # the recorded state after the step is authoritative
    return RecomputeResult(compared, bad, first)


def main_recompute(rec: Recording, *, rtol: float = 0.0) -> int:
    """Print the comparison; exit code 0 when identical, 1 on a divergence."""
    res = recompute(rec, rtol=rtol)
    exact = "bit for bit" if rtol == 0.0 else f"within rtol {rtol:g}"
    if res.first is None:
        print(f"recompute: {res.steps_compared} controller steps reproduce the recorded Δθ {exact}")
        return 0
    f = res.first
    hexed = ""
    if f.field == "dtheta":
        hexed = (
            f"\n  recorded   (hex) {[float(x).hex() for x in f.recorded]}"
            f"\n  recomputed (hex) {[float(x).hex() for x in f.recomputed]}"
        )
    print(
        f"recompute: {res.divergences} of {res.steps_compared} controller steps differ; "
        f"first at step {f.step} ({f.field}):\n  recorded   {f.recorded}\n"
        f"  recomputed {f.recomputed}{hexed}"
    )
    return 1
