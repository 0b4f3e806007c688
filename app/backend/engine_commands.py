"""How the engine applies each command (a mixin of ``SessionEngine``).

``prevalidate`` runs in the sender's thread and refuses what is wrong whatever the
state (a pixel outside the image, a NaN, an out-of-range parameter); ``apply`` runs in
the loop thread, between two control steps, and refuses what the current state does
not allow. A refused command changes nothing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.backend import commands as c
from app.backend.engine_goals import BeyondGoals
from app.backend.goals import (
    Goal,
    GoalError,
    curvature_goal,
    goal_indices,
    target_goal,
    waypoint_goals,
)
from app.backend.paths import PathError
from app.backend.telemetry import EngineState, Phase
from app.control.config import ControllerConfig, J0Config

#: States in which a goal may be driven.
_CAN_START = (EngineState.HOMED, EngineState.PAUSED, EngineState.CONVERGED, EngineState.RUNNING)


#: Largest per-step bound an operator may set, as a fraction of the joint's range.
MAX_STEP_FRACTION = 0.05


class CommandRejected(ValueError):
    """The command is not valid now; the message says why."""


class CommandHandlers(BeyondGoals):
    """``prevalidate`` and ``apply`` for every command type (the S-shape, mixed, sensor and
    path goals: :class:`app.backend.engine_goals.BeyondGoals`)."""

    # ---------------------------------------------------------------- validation
    def prevalidate(self, cmd: c.Command) -> None:
        """State-free checks; raises :class:`CommandRejected` with a clear message."""
        res = self.parts.resolution
        try:
            self.prevalidate_beyond(cmd)
            if isinstance(cmd, c.SetTarget):
                target_goal(cmd.u, cmd.v, res)
            elif isinstance(cmd, c.SetWaypoints):
                waypoint_goals(cmd.points, res)
            elif isinstance(cmd, c.SetCurvature):
                curvature_goal(radius_px=cmd.radius_px, kappa=cmd.kappa)
            elif isinstance(cmd, c.SetParams):
                self._params_config(cmd)
            elif isinstance(cmd, c.Jog):
                self._jog_index(cmd.joint)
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
            elif isinstance(cmd, c.SetMode) and cmd.mode not in ("teleop", "autonomy"):
                raise CommandRejected(f"mode must be 'teleop' or 'autonomy', got {cmd.mode!r}")
        except (GoalError, PathError) as exc:
            raise CommandRejected(str(exc)) from None

    def _jog_index(self, joint: int | str) -> int:
        names = list(self.parts.arm.joint_names)
        if isinstance(joint, str):
            if joint not in names:
                raise CommandRejected(f"unknown joint {joint!r}; one of {names}")
            return names.index(joint)
        if not isinstance(joint, int) or not 0 <= joint < len(names):
            raise CommandRejected(f"joint index must be in [0, {len(names)}), got {joint!r}")
        return joint

    def _params_config(self, cmd: c.SetParams) -> ControllerConfig:
        cfg = self.controller_config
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
            n = len(self.parts.arm.joint_names)
            if len(cmd.step_max) != n:
                raise CommandRejected(f"step_max needs {n} entries, got {len(cmd.step_max)}")
            limits = self.parts.arm.joint_limits
            span = np.asarray(limits.upper, float) - np.asarray(limits.lower, float)
            for name, x, cap in zip(self.parts.arm.joint_names, cmd.step_max,
                                    MAX_STEP_FRACTION * span, strict=True):  # fmt: skip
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
                    }  # fmt: skip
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
        handler = getattr(self, "_on_" + type(cmd).__name__, None)
        if handler is None:
            raise CommandRejected(f"unknown command {type(cmd).__name__}")
        return handler(cmd)

    def _require(self, *states: EngineState, action: str) -> None:
        if self.state not in states:
            allowed = ", ".join(s.value for s in states)
            raise CommandRejected(f"cannot {action} in state {self.state.value} (needs {allowed})")

    # ---------------------------------------------------------------- goals
    def _set_goal(self, goal: Goal, waypoints: list[Goal], source: str, *, path=None) -> str:
        try:
            idx = goal_indices(goal, self.parts.roles)
        except GoalError as exc:
            raise CommandRejected(str(exc)) from None
        self.parts.roles.setdefault(goal.role, idx)  # e.g. "mixed" composed from tip + curvature
        if path is None:
            self._clear_path()
        kind_changed = self.goal is None or goal.kind != self.goal.kind
        self.goal, self.waypoints = goal, waypoints
        self._apply_goal_eps(goal)
        if self.controller is not None and not kind_changed:
            self.controller.set_goal(goal.gamma_d_array)
            self._apply_goal_weights(goal)
            if self.state is EngineState.CONVERGED:
                self.state = EngineState.RUNNING
        elif self.controller is not None:
            # Another feature (another N): a fresh estimate, keep running if we were.
            self.controller = self._new_controller(goal)
            self.phase_detector.reset()
            if self.state is EngineState.CONVERGED:
                self.state = EngineState.RUNNING
        self.emit("goal", f"goal: {goal.describe()}" + (f" (+{len(waypoints)} waypoints)" if waypoints else ""),
                  goal=goal.kind, gamma_d=list(goal.gamma_d), source=source,
                  waypoints=[list(w.gamma_d) for w in waypoints])  # fmt: skip
        return goal.describe()

    def _on_SetTarget(self, cmd: c.SetTarget) -> str:
        return self._set_goal(target_goal(cmd.u, cmd.v, self.parts.resolution), [], cmd.source)

    def _on_SetWaypoints(self, cmd: c.SetWaypoints) -> str:
        goals = waypoint_goals(cmd.points, self.parts.resolution)
        return self._set_goal(goals[0], goals[1:], cmd.source)

    def _on_SetCurvature(self, cmd: c.SetCurvature) -> str:
        return self._set_goal(
            curvature_goal(radius_px=cmd.radius_px, kappa=cmd.kappa), [], cmd.source
        )

    def _new_controller(self, goal: Goal):
        if self.controller_factory is not None:
            return self.controller_factory(self, goal)
        from app.backend.session_config import limits_coupling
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

    # ---------------------------------------------------------------- run control
    def _on_Start(self, cmd: c.Start) -> str:
        if self.estopped:
            raise CommandRejected("E-stop is active: Enable first")
        self._require(*_CAN_START, action="start")
        if self.goal is None:
            raise CommandRejected("no goal set: set a target or a curvature first")
        if self.path is not None and self.path_phase != "approach":
            self._restart_path()  # a path starts over with its approach
            self.goal = self._path_goal(self.path.start)
            if self.controller is not None:
                self.controller.set_goal(self.goal.gamma_d_array)
        if self.state is EngineState.HOMED or self.controller is None:
            self.controller = self._new_controller(self.goal)
            self.phase_detector.reset()
            self.phase = Phase.LEARNING
        self.mode = "autonomy"
        self.state = EngineState.RUNNING
        self.emit("state", f"running towards {self.goal.describe()}", source=cmd.source)
        return "running"

    def _on_Pause(self, cmd: c.Pause) -> str:
        self._require(EngineState.RUNNING, EngineState.CONVERGED, action="pause")
        self._hold()
        self.state = EngineState.PAUSED
        self.emit("state", "paused", source=cmd.source)
        return "paused"

    def _on_Resume(self, cmd: c.Resume) -> str:
        if self.estopped:
            raise CommandRejected("E-stop is active: Enable first")
        self._require(EngineState.PAUSED, action="resume")
        if self.goal is None or self.controller is None:
            raise CommandRejected("nothing to resume: Start instead")
        self._rebase_controller()
        self.mode = "autonomy"
        self.state = EngineState.RUNNING
        self.emit("state", "resumed", source=cmd.source)
        return "running"

    def _on_Stop(self, cmd: c.Stop) -> str:
        self._hold()
        if self.state in (EngineState.RUNNING, EngineState.PAUSED, EngineState.CONVERGED):
            self.state = EngineState.HOMED
        self.controller = None
        self.phase = Phase.IDLE
        self._jog_remaining[:] = 0.0
        self.emit("state", "stopped", source=cmd.source)
        return "stopped"

    def _on_EStop(self, cmd: c.EStop) -> str:
        # The hold already happened in submit(); here the state follows.
        self._estop_now(cmd.source)
        self.state = EngineState.FAULT
        self._fault_reason = "E-STOP"
        self.emit("estop", f"E-STOP from {cmd.source}: holding; Enable to continue", "error",
                  source=cmd.source)  # fmt: skip
        return "E-stop: holding"

    def _hold(self) -> None:
        with self._arm_lock:
            self.parts.arm.hold()
        self._jog_remaining[:] = 0.0

    def _rebase_controller(self) -> None:
        rebase = getattr(self.controller, "rebase", None)
        if rebase is not None:
            rebase()

    # ---------------------------------------------------------------- arm state
    def _on_Enable(self, cmd: c.Enable) -> str:
        arm = self.parts.arm
        with self._arm_lock:
            arm.enable()
            self._estop.clear()
            self.state = EngineState.ENABLED
            self._fault_reason = ""
            self.controller = None
            self.phase = Phase.IDLE
            self.emit("state", "enabled", source=cmd.source)
            if cmd.home:
                arm.home()
        return self._after_home() if cmd.home else "enabled"

    def _after_home(self) -> str:
        op = self.parts.arm.operating_state()
        if op.is_homed:
            self.state = EngineState.HOMED
            self.emit("state", "homed")
            return "homed"
        self.fault("homing failed")
        raise CommandRejected("homing failed")

    def _on_Home(self, cmd: c.Home) -> str:
        if self.estopped:
            raise CommandRejected("E-stop is active: Enable first")
        self._require(EngineState.ENABLED, EngineState.HOMED, action="home")
        with self._arm_lock:
            self.parts.arm.home()
        return self._after_home()

    def _on_Disable(self, cmd: c.Disable) -> str:
        with self._arm_lock:
            self.parts.arm.hold()
            self.parts.arm.disable()
        self.state = EngineState.DISABLED
        self.controller = None
        self.phase = Phase.IDLE
        self.emit("state", "disabled", source=cmd.source)
        return "disabled"

    # ---------------------------------------------------------------- teleop
    def _on_Jog(self, cmd: c.Jog) -> str:
        if self.estopped:
            raise CommandRejected("E-stop is active: Enable first")
        self._require(*_CAN_START, action="jog")
        i = self._jog_index(cmd.joint)
        if self.mode != "teleop":
            self.mode = "teleop"
            self.emit("mode", "teleop: operator drives the joints", source=cmd.source)
        self._jog_remaining[i] += float(cmd.delta)
        return f"jog {self.parts.arm.joint_names[i]} by {cmd.delta:g}"

    def _on_SetMode(self, cmd: c.SetMode) -> str:
        if cmd.mode == self.mode:
            return f"already in {cmd.mode}"
        if cmd.mode == "autonomy":
            self._jog_remaining[:] = 0.0
            self._rebase_controller()
        self.mode = cmd.mode
        self.emit("mode", f"mode: {cmd.mode}", source=cmd.source)
        return cmd.mode

    # ---------------------------------------------------------------- parameters and session
    def _on_SetParams(self, cmd: c.SetParams) -> str:
        cfg = self._params_config(cmd)
        j0_changed = cfg.j0 != self.controller_config.j0
        if cmd.eps_px is not None and (self.goal is None or self.goal.eps is None):
            self._session_eps = cfg.eps  # ε of px goals; a goal with its own unit keeps its ε
        self.controller_config = cfg
        if self.controller is not None:
            if j0_changed and self.goal is not None:
                self.controller = self._new_controller(self.goal)
                self.phase_detector.reset()
            else:
                self.controller.set_config(cfg)
        self.emit("params", "parameters changed", source=cmd.source,
                  config=dataclasses.asdict(cfg))  # fmt: skip
        return "parameters applied"

    def _on_SetNoGo(self, cmd: c.SetNoGo) -> str:
        self.nogo = tuple(tuple(float(x) for x in r) for r in cmd.rects)
        if not self.nogo and self.controller is not None:
            self.controller.set_feature_constraints([])
        self.emit("nogo", f"{len(self.nogo)} no-go region(s)", rects=[list(r) for r in self.nogo])
        return f"{len(self.nogo)} no-go region(s)"

    def _on_ChooseSession(self, cmd: c.ChooseSession) -> str:
        if self.state in (EngineState.RUNNING, EngineState.CONVERGED):
            raise CommandRejected("stop the running session before choosing another")
        if self.factory is None:
            raise CommandRejected("this session cannot be rebuilt (no factory)")
        robot = cmd.robot or self.parts.robot
        scene = cmd.scene or self.parts.scene
        seed = self.parts.seed if cmd.seed is None else int(cmd.seed)
        try:
            new_parts = self.factory(robot, scene, seed)
        except Exception as exc:  # noqa: BLE001 - a bad scene must not kill the session
            raise CommandRejected(f"cannot build {robot} in {scene}: {exc}") from None
        old = self.parts
        with self._arm_lock, self._source_lock, self._sample_lock:
            self.parts = new_parts
            self._latest_sample = None
        old.close()
        if new_parts.robot != old.robot:
            self._preset_for(new_parts)
        self._clear_path()
        self._reset_session_state()
        self.phase_detector.reset()
        self._sync_state_from_arm()
        self.emit(
            "session",
            f"session: {robot} in {scene}, seed {seed}",
            robot=robot,
            scene=scene,
            seed=seed,
        )
        return f"{robot} / {scene} / seed {seed}"

    def _preset_for(self, parts) -> None:
        """Another robot: its joints have other units and bounds, so take the method's preset."""
        from app.backend.session_config import method_config

        try:
            cfg = method_config(self.config.method, parts.robot, len(parts.arm.joint_names))
        except ValueError:
            return  # a method we have no preset for: keep what the operator set
        self.controller_config = cfg
        self.emit("params", f"parameters: the {self.config.method} preset for {parts.robot}",
                  config=dataclasses.asdict(cfg))  # fmt: skip

    def _on_AcquireControl(self, cmd: c.AcquireControl) -> str:
        msg = self.arbiter.acquire(cmd.source, force=cmd.force)
        self.emit("control", msg, source=cmd.source)
        return msg

    def _on_ReleaseControl(self, cmd: c.ReleaseControl) -> str:
        msg = self.arbiter.release(cmd.source)
        self.emit("control", msg, source=cmd.source)
        return msg
