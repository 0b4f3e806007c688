"""The simulated PSM's motion controller: every joint of the PSM, the jaw, trajectories, modes.

It sits between the CRTK topics (:mod:`.psm_node`) and the wrapped arm, which only moves the joint
map's inputs. It keeps the full ``N``-joint setpoint (joints that no input drives are virtual: their
measured position is their setpoint), the jaw as its own joint, the ``move_*`` trajectories
(:mod:`.trajectory`, streamed to the arm every :meth:`tick`), effort commands (no dynamics: the
position is held and the commanded effort is reported), and the node-level state (tracking-error
FAULT, PAUSED, unhomed). Commands that the dVRK would ignore raise :class:`Refused` with the
dVRK's warning text (without the arm name).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

import numpy as np

from app.backend.crtk.jointmap import JointMap
from app.backend.crtk.simulated.psm_jaw import Jaw, JointSample
from app.backend.crtk.simulated.psm_kinematics import PsmKinematics
from app.backend.crtk.simulated.trajectory import Trajectory, psm_limits
from app.interfaces.arm import Arm, ArmState, OperatingState


def joint_limits(jm: JointMap, arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits ``(lower, upper)`` of the PSM: the joint map's, narrowed for driven joints to
    what the wrapped arm's input limits allow (``q_j = s_j u_i``), so that no goal the PSM
    accepts is clipped again, differently, by the arm."""
    lower, upper = jm.lower.copy(), jm.upper.copy()
    limits = arm.joint_limits
    a = jm.matrix
    for j, i in zip(*np.nonzero(a), strict=True):
        ends = sorted((a[j, i] * limits.lower[i], a[j, i] * limits.upper[i]))
        lower[j], upper[j] = max(lower[j], ends[0]), min(upper[j], ends[1])
    return lower, upper


class Refused(RuntimeError):
    """A command the dVRK ignores; the message is its warning text (``servo_jp, arm not ready``)."""


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """What the node publishes at one tick."""

    measured: JointSample
    setpoint: JointSample
    jaw_measured: JointSample
    jaw_setpoint: JointSample
    state: OperatingState


class PsmMotion:
    """The PSM's joint-level controller around ``arm`` (see module docstring).

    Args:
        arm: The wrapped arm (its joints are ``jm``'s inputs).
        jm: The joint map (joints, limits, tolerances, home).
        kinematics: The chain, for Cartesian commands (None: joint space only).
        period_s: Control period, s (a move lasts at least one).
        clock: Monotonic time source, s.
        on_fault: Called with the tracking-error mask ``(N,) bool`` when a goal faults the arm,
            before the FAULT state can be read (the dVRK's error message comes first).
    """

    def __init__(
        self,
        arm: Arm,
        jm: JointMap,
        kinematics: PsmKinematics | None = None,
        period_s: float = 0.01,
        clock: Callable[[], float] = time.monotonic,
        on_fault: Callable[[np.ndarray], None] | None = None,
    ) -> None:
        self._on_fault = on_fault
        self.arm, self.map, self.kin, self.period_s, self._clock = (
            arm,
            jm,
            kinematics,
            period_s,
            clock,
        )
        n = len(jm.joints)
        self.lower, self.upper = joint_limits(jm, arm)
        """Joint limits, rad or m (:func:`joint_limits`)."""
        self.v_max, self.a_max = psm_limits(n)
        self.ratio = 1.0
        """``trajectory_j/ratio``: fraction of ``v_max`` / ``a_max`` used by moves, in (0, 1]."""
        self.jaw = Jaw(kinematics.tool if kinematics else "", period_s)
        """The jaw joint (``/PSM1/jaw/*``)."""
        self._lock = threading.RLock()
        self._sp = jm.home.copy()  # full setpoint; the arm's inputs override the driven joints
        self._sp_v = np.zeros(n)
        self._effort = np.zeros(n)
        self._traj: Trajectory | None = None
        self._overlay: ArmState | None = None
        self._unhomed = False
        self._homing = False
        self._prev: tuple[float, np.ndarray] | None = None
        self._meas_v = np.zeros(n)
        a = np.abs(jm.matrix)
        tol = [
            float(np.min(jm.tolerance[a[:, i] > 0] / a[a[:, i] > 0, i])) for i in range(a.shape[1])
        ]
        self._step_margin = 0.5 * np.array(tol)  # streamed input never leads the arm by more

    # --- state ---------------------------------------------------------------------------------
    def _busy(self) -> bool:
        return self._traj is not None or self.jaw.busy

    def state(self) -> OperatingState:
        """The published state: the arm's, with the node's FAULT/PAUSED, unhome and moves."""
        with self._lock:
            s = self.arm.operating_state()
            homed = s.is_homed and not self._unhomed and not self._homing
            if self._overlay is not None:
                return OperatingState(self._overlay, homed, False)
            return OperatingState(s.state, homed, s.is_busy or self._homing or self._busy())

    def _ready(self, what: str) -> None:
        s = self.state()
        if s.state is not ArmState.ENABLED or not s.is_homed:
            raise Refused(f"{what}, arm not ready")

    def _measured(self) -> np.ndarray:
        return self.map.to_joints(self.arm.measured_js().position, self._sp)

    def _setpoint(self) -> np.ndarray:
        return self.map.to_joints(self.arm.setpoint_js().position, self._sp)

    def setpoint(self) -> np.ndarray:
        """The full joint setpoint ``(N,)``."""
        with self._lock:
            return self._setpoint()

    def measured(self) -> np.ndarray:
        """The full measured joint position ``(N,)``."""
        with self._lock:
            return self._measured()

    # --- joint commands -------------------------------------------------------------------------
    def check_size(
        self, values: list[float] | tuple[float, ...], what: str, n: int | None = None
    ) -> np.ndarray:
        """``values`` as an array of the expected size and finite, else :class:`Refused`."""
        n = len(self.map.joints) if n is None else n
        if len(values) != n:
            raise Refused(f"{what}, expected {n} joints, got {len(values)}")
        q = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(q)):
            raise Refused(f"{what}, non-finite value")
        return q

    def servo_jp(
        self, q: np.ndarray, velocity: np.ndarray | None = None, what: str = "servo_jp"
    ) -> np.ndarray | None:
        """Stream an absolute goal (no interpolation); returns the tracking-error mask on a fault."""
        with self._lock:
            self._ready(what)
            goal = np.clip(q, self.lower, self.upper)
            excess = np.abs(goal - self._measured()) > self.map.tolerance
            if np.any(excess):
                self._overlay = ArmState.FAULT
                self._traj = None
                self.jaw.hold()
                self.arm.disable()  # the PID disables itself
                if self._on_fault is not None:
                    self._on_fault(excess)
                return excess
            self._traj = None
            self._effort[:] = 0.0
            self._send(goal)
            self._sp_v = np.zeros_like(goal) if velocity is None else velocity
            return None

    def servo_jr(self, dq: np.ndarray) -> np.ndarray | None:
        """``servo_jp(setpoint + dq)``: relative to the latest setpoint, as CRTK defines it."""
        with self._lock:
            self._ready("servo_jr")
            return self.servo_jp(self._setpoint() + dq, what="servo_jr")

    def _send(self, q: np.ndarray) -> None:
        self._sp = np.where(self.map.driven, self._sp, q)
        # a snake pair is one actuator: the PID receives the sum, each joint gets the mean
        self.arm.servo_jp(self.map.to_inputs(q))

    def move_jp(self, q: np.ndarray, what: str = "move_jp") -> None:
        """Start a trajectory to ``q`` from the current setpoint (pre-empts any move or servo)."""
        with self._lock:
            self._ready(what)
            goal = np.clip(q, self.lower, self.upper)
            self._effort[:] = 0.0
            self._traj = Trajectory(
                self._setpoint(),
                goal,
                self.v_max * self.ratio,
                self.a_max * self.ratio,
                self._clock(),
                self.period_s,
            )

    def move_jr(self, dq: np.ndarray) -> None:
        """``move_jp(setpoint + dq)``."""
        with self._lock:
            self._ready("move_jr")
            self.move_jp(self._setpoint() + dq, what="move_jr")

    def servo_jf(self, effort: np.ndarray, what: str = "servo_jf") -> None:
        """Effort mode: the position is held (no dynamics) and ``effort`` reported, N m or N."""
        with self._lock:
            self._ready(what)
            self._traj = None
            self._effort = np.asarray(effort, float).copy()

    def hold(self) -> None:
        """Stop any move or effort command and hold the current setpoint."""
        with self._lock:
            self._traj = None
            self._effort[:] = 0.0
            self.jaw.hold()
            self.arm.hold()

    def set_ratio(self, ratio: float) -> None:
        """Scale of moves' speed and acceleration limits, in (0, 1]."""
        if not 0.0 < ratio <= 1.0:
            raise Refused(f"trajectory_j/set_ratio, ratio must be in ]0, 1], got {ratio}")
        self.ratio = float(ratio)

    # --- jaw ------------------------------------------------------------------------------------
    def jaw_servo_jp(self, q: float) -> None:
        """Stream the jaw angle, rad (clipped to the tool's jaw limits)."""
        with self._lock:
            self._ready("jaw/servo_jp")
            self.jaw.servo_jp(q)

    def jaw_move_jp(self, q: float) -> None:
        """Move the jaw along a trajectory, rad; the arm is busy until it ends."""
        with self._lock:
            self._ready("jaw/move_jp")
            self.jaw.move_jp(q, self.ratio, self._clock())

    def jaw_servo_jf(self, effort: float) -> None:
        """Jaw effort, N m (held position, reported effort)."""
        with self._lock:
            self._ready("jaw/servo_jf")
            self.jaw.servo_jf(effort)

    # --- Cartesian ------------------------------------------------------------------------------
    def _ik(self, pose: np.ndarray, what: str) -> np.ndarray:
        if self.kin is None:
            raise Refused(f"{what}, no kinematics for this tool (joint space only)")
        if np.linalg.norm(pose[:3, 3]) < 1e-3:
            raise Refused(f"{what}, can't solve IK too close to RCM")
        result = self.kin.inverse(pose, self._setpoint())
        if not result.ok:
            raise Refused(f"{what}, {result.message}")
        return result.q

    def servo_cp(self, pose: np.ndarray) -> np.ndarray | None:
        """Stream a tooltip pose ``(4, 4)`` in the local frame (IK, then ``servo_jp``)."""
        with self._lock:
            self._ready("servo_cp")
            return self.servo_jp(self._ik(pose, "servo_cp"), what="servo_cp")

    def move_cp(self, pose: np.ndarray) -> None:
        """Move to a tooltip pose: IK, then a joint trajectory (as the dVRK 2.x does)."""
        with self._lock:
            self._ready("move_cp")
            self.move_jp(self._ik(pose, "move_cp"), what="move_cp")

    def servo_cf(self, wrench: np.ndarray, body: bool) -> None:
        """Cartesian effort ``(6,)`` (force N, torque N m): ``servo_jf(J^T w)``."""
        with self._lock:
            self._ready("servo_cf")
            if self.kin is None:
                raise Refused("servo_cf, no kinematics for this tool (joint space only)")
            q = self._setpoint()
            jac = self.kin.body_jacobian(q) if body else self.kin.spatial_jacobian(q)
            self.servo_jf(jac.T @ wrench, what="servo_cf")

    # --- state commands -------------------------------------------------------------------------
    def enable(self) -> None:
        with self._lock:
            self._overlay = None
            self.arm.enable()

    def disable(self) -> None:
        with self._lock:
            self._overlay, self._traj = None, None
            self.jaw.hold()
            self.arm.disable()

    def home(self) -> None:
        """Home the arm (blocking), then its virtual joints along a trajectory."""
        with self._lock:
            if self._overlay is ArmState.FAULT:
                raise Refused("home, arm in FAULT, enable first")
            if self.state().is_homed and self.state().state is ArmState.ENABLED:
                return  # already homed: nothing moves
            self._homing = True  # busy and not homed until the virtual joints are home too
        try:
            self.arm.home()  # not under the lock: the arm stays readable meanwhile
        finally:
            with self._lock:
                self._homing = False
                if self.arm.operating_state().is_homed:
                    self._unhomed = False
                    home = np.where(self.map.driven, self._setpoint(), self.map.home)
                    self._traj = Trajectory(
                        self._setpoint(), home, self.v_max, self.a_max, self._clock(), self.period_s
                    )

    def unhome(self) -> None:
        with self._lock:
            self._traj = None
            self.jaw.hold()
            self._unhomed = True

    def pause(self) -> None:
        with self._lock:
            if self._overlay is None:
                self.hold()
                self._overlay = ArmState.PAUSED

    def resume(self) -> None:
        with self._lock:
            if self._overlay is ArmState.PAUSED:
                self._overlay = None

    # --- time -----------------------------------------------------------------------------------
    def tick(self) -> Snapshot:
        """Advance trajectories, stream them to the arm, and sample every joint."""
        with self._lock:
            now = self._clock()
            if self._traj is not None:
                self._advance(now)
            jaw = self.jaw.tick(now)
            measured, setpoint = self._measured(), self._setpoint()
            if self._prev is not None and now > self._prev[0]:
                raw = (measured - self._prev[1]) / (now - self._prev[0])
                self._meas_v = 0.5 * self._meas_v + 0.5 * raw  # light smoothing of the difference
            self._prev = (now, measured)
            return Snapshot(
                measured=JointSample(measured, self._meas_v.copy(), self._effort.copy()),
                setpoint=JointSample(setpoint, self._sp_v.copy(), self._effort.copy()),
                jaw_measured=jaw,
                jaw_setpoint=jaw,
                state=self.state(),
            )

    def _advance(self, now: float) -> None:
        traj = self._traj
        assert traj is not None
        s = self.arm.operating_state()
        if s.state is not ArmState.ENABLED or self._overlay is not None:
            self._traj = None
            return
        q, v = traj.at(now)
        self._sp = np.where(self.map.driven, self._sp, q)
        self._sp_v = v
        if not s.is_busy:  # the arm is not homing: stream its inputs, never far ahead of it
            u = self.map.to_inputs(q)
            meas = self.arm.measured_js().position
            u = np.clip(u, meas - self._step_margin, meas + self._step_margin)
            self.arm.servo_jp(u)
            if traj.done(now) and np.allclose(u, self.map.to_inputs(traj.goal), atol=1e-9):
                self._traj, self._sp_v = None, np.zeros_like(v)
