"""How the engine applies each command: one handler per command type, in a typed table.

:meth:`CommandHandlers.prevalidate` runs in the sender's thread and refuses what is wrong
whatever the state (a pixel outside the image, a NaN, an out-of-range parameter);
:meth:`CommandHandlers.apply` runs in the loop thread, between two control steps, and refuses
what the current state does not allow. A refused command changes nothing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.arbiter import Arbiter
from app.backend.engine.context import EngineContext, rebase
from app.backend.engine.goal_commands import GOAL_COMMANDS, GoalSetter
from app.backend.engine.parts import PartsFactory, SessionParts
from app.backend.engine.path_following import PathFollower
from app.backend.engine.pick_commands import PickRejected, apply_pick, check_pick
from app.backend.engine.samples import SampleBoard
from app.backend.engine.state import CAN_START
from app.backend.engine.telemetry import EngineState, Phase
from app.backend.goals.goal import GoalError
from app.backend.goals.paths import PathError
from app.control.config import ControllerConfig, J0Config

S = EngineState

#: Largest per-step bound an operator may set, as a fraction of the joint's range.
MAX_STEP_FRACTION = 0.05


class CommandRejected(ValueError):
    """The command is not valid now; the message says why."""


class EngineControls(EngineContext, Protocol):
    """What the handlers need of the engine beyond :class:`EngineContext`."""

    arbiter: Arbiter
    factory: PartsFactory | None
    samples: SampleBoard

    def estop_now(self) -> None:
        """Latch the E-stop and hold at once."""
        ...

    def clear_estop(self) -> None:
        """Release the E-stop latch (Enable)."""
        ...

    def replace_parts(self, parts: SessionParts) -> None:
        """Swap in a new session's parts (the old ones are closed), fresh session state."""
        ...

    def preset_for(self, parts: SessionParts) -> None:
        """Take the method's preset for another robot's joints."""
        ...


Handler = Callable[[Any], str]
"""Applies one command (of the type it is registered for); returns what happened."""


class CommandHandlers:
    """``prevalidate`` and ``apply`` for every command type."""

    def __init__(self, ctx: EngineControls, goals: GoalSetter, path: PathFollower) -> None:
        self.ctx = ctx
        self.goals = goals
        self.path = path
        self.table: dict[type[c.Command], Handler] = {
            c.SetTarget: self._goal,
            c.SetWaypoints: self._goal,
            c.SetCurvature: self._goal,
            c.SetShape: self._goal,
            c.SetMixed: self._goal,
            c.SetSensorTarget: self._goal,
            c.SetPath: self.goals.set_path,
            c.Start: self._start,
            c.Pause: self._pause,
            c.Resume: self._resume,
            c.Stop: self._stop,
            c.EStop: self._estop,
            c.Enable: self._enable,
            c.Home: self._home,
            c.Disable: self._disable,
            c.Jog: self._jog,
            c.SetMode: self._set_mode,
            c.SetParams: self._set_params,
            c.SetNoGo: self._set_nogo,
            c.ChooseSession: self._choose_session,
            c.AcquireControl: self._acquire,
            c.ReleaseControl: self._release,
            c.SourceGone: self._source_gone,
            c.PickPoints: self._pick,
        }
        """Command type -> its handler."""

    # ---------------------------------------------------------------- validation
    def prevalidate(self, cmd: c.Command) -> None:
        """State-free checks; raises :class:`CommandRejected` with a clear message."""
        try:
            if isinstance(cmd, GOAL_COMMANDS):
                self.goals.check(cmd)
            elif isinstance(cmd, c.SetParams):
                self.params_config(cmd)
            elif isinstance(cmd, c.Jog):
                self.jog_index(cmd.joint)
                if not (isinstance(cmd.delta, int | float) and math.isfinite(cmd.delta)):
                    raise CommandRejected(f"jog delta must be a finite number, got {cmd.delta!r}")
            elif isinstance(cmd, c.SetNoGo):
                for r in cmd.rects:
                    if (
                        len(r) != 4
                        or not all(math.isfinite(x) for x in r)
                        or r[0] >= r[2]
                        or r[1] >= r[3]
                    ):
                        raise CommandRejected(
                            f"no-go rectangle must be (u_min, v_min, u_max, v_max), got {r!r}"
                        )
            elif isinstance(cmd, c.PickPoints):
                check_pick(self.ctx, cmd)
            elif isinstance(cmd, c.SetMode) and cmd.mode not in ("teleop", "autonomy"):
                raise CommandRejected(f"mode must be 'teleop' or 'autonomy', got {cmd.mode!r}")
        except (GoalError, PathError, PickRejected) as exc:
            raise CommandRejected(str(exc)) from None

    def jog_index(self, joint: int | str) -> int:
        """The index of ``joint`` (an index or a name) among the controlled inputs."""
        names = list(self.ctx.parts.arm.joint_names)
        if isinstance(joint, str):
            if joint not in names:
                raise CommandRejected(f"unknown joint {joint!r}; one of {names}")
            return names.index(joint)
        if not isinstance(joint, int) or not 0 <= joint < len(names):
            raise CommandRejected(f"joint index must be in [0, {len(names)}), got {joint!r}")
        return joint

    def params_config(self, cmd: c.SetParams) -> ControllerConfig:
        """The controller configuration ``cmd`` asks for (checked, not applied)."""
        cfg = self.ctx.controller_config
        changes: dict = {}
        for name in ("beta", "eps_px", "filter_lambda", "j0_scale"):
            value = getattr(cmd, name)
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value)):
                raise CommandRejected(f"{name} must be a finite number, got {value!r}")
        if cmd.beta is not None:
            changes["beta"] = float(cmd.beta)
        if cmd.eps_px is not None:
            changes["eps"] = float(cmd.eps_px)
        if cmd.filter_lambda is not None:
            changes["filter_lambda"] = float(cmd.filter_lambda)
        if cmd.qp_backend is not None:
            changes["qp_backend"] = cmd.qp_backend
        if cmd.step_max is not None:
            n = len(self.ctx.parts.arm.joint_names)
            if len(cmd.step_max) != n:
                raise CommandRejected(f"step_max needs {n} entries, got {len(cmd.step_max)}")
            limits = self.ctx.parts.arm.joint_limits
            span = np.asarray(limits.upper, float) - np.asarray(limits.lower, float)
            for name, x, cap in zip(
                self.ctx.parts.arm.joint_names, cmd.step_max, MAX_STEP_FRACTION * span, strict=True
            ):
                if not (isinstance(x, int | float) and math.isfinite(x) and 0 < x <= cap):
                    raise CommandRejected(
                        f"step_max for {name} must be in (0, {cap:.4g}] ({MAX_STEP_FRACTION:.0%}"
                        f" of the joint's range, so one step cannot trip the arm's tracking"
                        f" fault), got {x!r}"
                    )
            changes["step_max"] = tuple(float(x) for x in cmd.step_max)
            changes["step_min"] = None
        if cmd.j0_mode is not None or cmd.j0_scale is not None:
            j0 = cfg.j0
            try:
                changes["j0"] = J0Config(
                    **{
                        **dataclasses.asdict(j0),
                        "mode": cmd.j0_mode if cmd.j0_mode is not None else j0.mode,
                        "scale": float(cmd.j0_scale) if cmd.j0_scale is not None else j0.scale,
                        "matrix": j0.matrix,
                        "probe_delta": j0.probe_delta,
                    }
                )
            except (TypeError, ValueError) as exc:
                raise CommandRejected(str(exc)) from None
        try:
            return dataclasses.replace(cfg, **changes)
        except (TypeError, ValueError) as exc:
            raise CommandRejected(f"invalid parameters: {exc}") from None

    # ---------------------------------------------------------------- dispatch
    def apply(self, cmd: c.Command) -> str:
        """Apply one command between two steps; returns what happened."""
        handler = self.table.get(type(cmd))
        if handler is None:
            raise CommandRejected(f"unknown command {type(cmd).__name__}")
        return handler(cmd)

    def _require(self, *states: EngineState, action: str) -> None:
        state = self.ctx.machine.state
        if state not in states:
            allowed = ", ".join(s.value for s in states)
            raise CommandRejected(f"cannot {action} in state {state.value} (needs {allowed})")

    def _no_estop(self) -> None:
        if self.ctx.estopped:
            raise CommandRejected("E-stop is active: Enable first")

    # ---------------------------------------------------------------- goals
    def _goal(self, cmd: c.Command) -> str:
        goals = self.goals.goals_of(cmd)
        try:
            return self.goals.set(goals[0], goals[1:], cmd.source)
        except GoalError as exc:
            raise CommandRejected(str(exc)) from None

    # ---------------------------------------------------------------- run control
    def _start(self, cmd: c.Start) -> str:
        ctx, s = self.ctx, self.ctx.session
        self._no_estop()
        self._require(*CAN_START, action="start")
        if s.goal is None:
            raise CommandRejected("no goal set: set a target or a curvature first")
        if self.path.path is not None and self.path.phase != "approach":
            self.path.restart()  # a path starts over with its approach
            s.goal = self.path.goal_at(self.path.path.start)
            if s.controller is not None:
                s.controller.set_goal(s.goal.gamma_d_array)
        if ctx.machine.state is S.HOMED or s.controller is None:
            ctx.restart_estimate(s.goal)
            s.phase = Phase.LEARNING
        s.mode = "autonomy"
        ctx.machine.to(S.RUNNING)
        ctx.emit("state", f"running towards {s.goal.describe()}", source=cmd.source)
        return "running"

    def _pause(self, cmd: c.Pause) -> str:
        self._require(S.RUNNING, S.CONVERGED, action="pause")
        self.ctx.hold()
        self.ctx.machine.to(S.PAUSED)
        self.ctx.emit("state", "paused", source=cmd.source)
        return "paused"

    def _resume(self, cmd: c.Resume) -> str:
        s = self.ctx.session
        self._no_estop()
        self._require(S.PAUSED, action="resume")
        if s.goal is None or s.controller is None:
            raise CommandRejected("nothing to resume: Start instead")
        rebase(s.controller)
        s.mode = "autonomy"
        self.ctx.machine.to(S.RUNNING)
        self.ctx.emit("state", "resumed", source=cmd.source)
        return "running"

    def _stop(self, cmd: c.Stop) -> str:
        ctx, s = self.ctx, self.ctx.session
        ctx.hold()
        if ctx.machine.state in (S.RUNNING, S.PAUSED, S.CONVERGED):
            ctx.machine.to(S.HOMED)
        s.controller = None
        s.phase = Phase.IDLE
        ctx.emit("state", "stopped", source=cmd.source)
        return "stopped"

    def _estop(self, cmd: c.EStop) -> str:
        # The hold already happened in submit(); here the state follows.
        self.ctx.estop_now()
        self.ctx.machine.estop()
        self.ctx.emit(
            "estop",
            f"E-STOP from {cmd.source}: holding; Enable to continue",
            "error",
            source=cmd.source,
        )
        return "E-stop: holding"

    # ---------------------------------------------------------------- arm state
    def _enable(self, cmd: c.Enable) -> str:
        ctx, s = self.ctx, self.ctx.session
        arm = ctx.parts.arm
        with ctx.arm_lock:
            arm.enable()
            ctx.clear_estop()
            ctx.machine.to(S.ENABLED)
            s.controller = None
            s.phase = Phase.IDLE
            ctx.emit("state", "enabled", source=cmd.source)
            if cmd.home:
                arm.home()
        return self._after_home() if cmd.home else "enabled"

    def _after_home(self) -> str:
        if self.ctx.parts.arm.operating_state().is_homed:
            self.ctx.machine.to(S.HOMED)
            self.ctx.emit("state", "homed")
            return "homed"
        self.ctx.fault("homing failed")
        raise CommandRejected("homing failed")

    def _home(self, cmd: c.Home) -> str:
        self._no_estop()
        self._require(S.ENABLED, S.HOMED, action="home")
        with self.ctx.arm_lock:
            self.ctx.parts.arm.home()
        return self._after_home()

    def _disable(self, cmd: c.Disable) -> str:
        ctx, s = self.ctx, self.ctx.session
        with ctx.arm_lock:
            ctx.parts.arm.hold()
            ctx.parts.arm.disable()
        ctx.machine.to(S.DISABLED)
        s.controller = None
        s.phase = Phase.IDLE
        ctx.emit("state", "disabled", source=cmd.source)
        return "disabled"

    # ---------------------------------------------------------------- teleop
    def _jog(self, cmd: c.Jog) -> str:
        s = self.ctx.session
        self._no_estop()
        self._require(*CAN_START, action="jog")
        i = self.jog_index(cmd.joint)
        if s.mode != "teleop":
            s.mode = "teleop"
            self.ctx.emit("mode", "teleop: operator drives the joints", source=cmd.source)
        s.jog_remaining[i] += float(cmd.delta)
        return f"jog {self.ctx.parts.arm.joint_names[i]} by {cmd.delta:g}"

    def _set_mode(self, cmd: c.SetMode) -> str:
        s = self.ctx.session
        if cmd.mode == s.mode:
            return f"already in {cmd.mode}"
        if cmd.mode == "autonomy":
            s.jog_remaining[:] = 0.0
            rebase(s.controller)
        s.mode = cmd.mode
        self.ctx.emit("mode", f"mode: {cmd.mode}", source=cmd.source)
        return cmd.mode

    # ---------------------------------------------------------------- parameters and session
    def _set_params(self, cmd: c.SetParams) -> str:
        ctx, s = self.ctx, self.ctx.session
        cfg = self.params_config(cmd)
        j0_changed = cfg.j0 != ctx.controller_config.j0
        if cmd.eps_px is not None and (s.goal is None or s.goal.eps is None):
            self.goals.session_eps = cfg.eps  # ε of px goals; a goal with its own unit keeps its ε
        ctx.controller_config = cfg
        if s.controller is not None:
            if j0_changed and s.goal is not None:
                ctx.restart_estimate(s.goal)
            else:
                s.controller.set_config(cfg)
        ctx.emit("params", "parameters changed", source=cmd.source, config=dataclasses.asdict(cfg))
        return "parameters applied"

    def _set_nogo(self, cmd: c.SetNoGo) -> str:
        s = self.ctx.session
        s.nogo = tuple(tuple(float(x) for x in r) for r in cmd.rects)
        if not s.nogo and s.controller is not None:
            s.controller.set_feature_constraints([])
        self.ctx.emit("nogo", f"{len(s.nogo)} no-go region(s)", rects=[list(r) for r in s.nogo])
        return f"{len(s.nogo)} no-go region(s)"

    def _choose_session(self, cmd: c.ChooseSession) -> str:
        ctx = self.ctx
        if ctx.machine.state in (S.RUNNING, S.CONVERGED):
            raise CommandRejected("stop the running session before choosing another")
        if ctx.factory is None:
            raise CommandRejected("this session cannot be rebuilt (no factory)")
        robot = cmd.robot or ctx.parts.robot
        scene = cmd.scene or ctx.parts.scene
        seed = ctx.parts.seed if cmd.seed is None else int(cmd.seed)
        if cmd.tracker not in (None, "markers", "lk"):
            raise CommandRejected(f"tracker must be 'markers' or 'lk', got {cmd.tracker!r}")
        factory: Any = ctx.factory
        extra = {} if cmd.tracker is None else {"tracker": cmd.tracker}
        try:
            new_parts = factory(robot, scene, seed, **extra)
        except TypeError as exc:
            raise CommandRejected(f"this session cannot change its tracker: {exc}") from None
        except Exception as exc:  # noqa: BLE001 - a bad scene must not kill the session
            raise CommandRejected(f"cannot build {robot} in {scene}: {exc}") from None
        if new_parts.robot != ctx.parts.robot:
            ctx.preset_for(new_parts)
        ctx.replace_parts(new_parts)
        ctx.emit(
            "session",
            f"session: {robot} in {scene}, seed {seed}, tracker {new_parts.tracker}",
            robot=robot,
            scene=scene,
            seed=seed,
            tracker=new_parts.tracker,
        )
        return f"{robot} / {scene} / seed {seed}"

    def _acquire(self, cmd: c.AcquireControl) -> str:
        msg = self.ctx.arbiter.acquire(cmd.source, force=cmd.force)
        self.ctx.emit("control", msg, source=cmd.source)
        return msg

    def _release(self, cmd: c.ReleaseControl) -> str:
        msg = self.ctx.arbiter.release(cmd.source)
        self.ctx.emit("control", msg, source=cmd.source)
        return msg

    def _pick(self, cmd: c.PickPoints) -> str:
        try:  # allowed under E-stop too: picking moves nothing
            return apply_pick(self.ctx, self.ctx.samples.source_lock, cmd)
        except PickRejected as exc:
            raise CommandRejected(str(exc)) from None

    def _source_gone(self, cmd: c.SourceGone) -> str:
        # control was freed in submit(), at once
        return f"{cmd.source} is gone"
