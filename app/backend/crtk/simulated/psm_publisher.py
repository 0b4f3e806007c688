"""What the simulated PSM publishes and serves: state topics, events, kinematics services.

Each :meth:`PsmPublisher.publish` turns one :class:`~.psm_motion.Snapshot` into the dVRK's state
topics (joint, jaw, Cartesian: pose, twist, wrench, Jacobians) with one header stamp. Cartesian
values come from the PSM-plus-tool kinematics: ``measured_cp`` from the measured joints,
``setpoint_cp`` from the setpoint, ``measured_cv = J(q) q_dot`` (spatial Jacobian, base frame),
``measured_cf`` the wrench whose ``J^T w`` is the joint effort (least squares). No base frame is
ever set, so ``measured_cp`` equals ``local/measured_cp`` (frame ``<arm>_base``, the RCM).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from app.backend.crtk.jointmap import outer_name
from app.backend.crtk.msgconv import message_class
from app.backend.crtk.simulated import psm_messages as pm
from app.interfaces.arm import ArmEvent, ArmState, OperatingState

if TYPE_CHECKING:
    from app.backend.crtk.simulated.psm_kinematics import PsmKinematics
    from app.backend.crtk.simulated.psm_motion import PsmMotion, Snapshot

_STATE_TOPICS = {
    "measured_js": "sensor_msgs/JointState",
    "setpoint_js": "sensor_msgs/JointState",
    "jaw/measured_js": "sensor_msgs/JointState",
    "jaw/setpoint_js": "sensor_msgs/JointState",
    "measured_cp": "geometry_msgs/PoseStamped",
    "setpoint_cp": "geometry_msgs/PoseStamped",
    "local/measured_cp": "geometry_msgs/PoseStamped",
    "local/setpoint_cp": "geometry_msgs/PoseStamped",
    "measured_cv": "geometry_msgs/TwistStamped",
    "spatial/measured_cf": "geometry_msgs/WrenchStamped",
    "body/measured_cf": "geometry_msgs/WrenchStamped",
    "spatial/jacobian": "std_msgs/Float64MultiArray",
    "body/jacobian": "std_msgs/Float64MultiArray",
    "goal_reached": "std_msgs/Bool",
}
_LATCHED = {
    "error": "std_msgs/String",
    "warning": "std_msgs/String",
    "status": "std_msgs/String",
    "trajectory_j/ratio": "std_msgs/Float64",
}


class PsmPublisher:
    """The PSM's publishers and services in namespace ``ns``.

    Args:
        rospy: The process's rospy (node initialised).
        ns: Namespace with a leading slash (``/PSM1``).
        name: Arm name for messages and frames (``PSM1``).
        joint_names: Names carried by ``measured_js`` (plain or ``outer_*``).
        kinematics: The chain (None: no Cartesian topics are filled).
        operating_state_type: Type of ``operating_state`` (``crtk_msgs/OperatingState``).
    """

    def __init__(
        self,
        rospy: Any,
        ns: str,
        name: str,
        joint_names: list[str],
        kinematics: PsmKinematics | None,
        operating_state_type: str,
    ) -> None:
        self._rospy, self._ns, self.name, self._names, self.kin = (
            rospy,
            ns,
            name,
            joint_names,
            kinematics,
        )
        outer = joint_names[0].startswith("outer_")
        self._jaw_name = [outer_name("jaw") if outer else "jaw"]
        self._cls = {t: message_class(t) for t in {*_STATE_TOPICS.values(), *_LATCHED.values()}}
        self._cls["state"] = message_class(operating_state_type)
        self._dim = message_class("std_msgs/MultiArrayDimension")
        pub = lambda topic, cls, latch=False: rospy.Publisher(  # noqa: E731
            f"{ns}/{topic}", cls, queue_size=10, latch=latch
        )
        self._pubs = {t: pub(t, self._cls[c]) for t, c in _STATE_TOPICS.items()}
        self._pubs.update({t: pub(t, self._cls[c], True) for t, c in _LATCHED.items()})
        self._pubs["operating_state"] = pub("operating_state", self._cls["state"], True)
        self._lock = threading.Lock()
        self._published: OperatingState | None = None
        self._last_stamp = 0.0
        self._move_pending = False

    # --- events ---------------------------------------------------------------------------------
    def say(self, level: str, text: str) -> None:
        """Publish ``text`` on ``error``, ``warning`` or ``status``."""
        self._pubs[level].publish(self._cls["std_msgs/String"](data=text))

    def ratio(self, value: float) -> None:
        """Publish ``trajectory_j/ratio``."""
        self._pubs["trajectory_j/ratio"].publish(self._cls["std_msgs/Float64"](data=value))

    def _stamp(self) -> Any:
        """``rospy.Time.now()``, strictly after the last state stamp (clients order by it)."""
        now = self._rospy.Time.now()
        if now.to_sec() <= self._last_stamp:
            now = self._rospy.Time.from_sec(self._last_stamp + 1e-6)
        self._last_stamp = now.to_sec()
        return now

    def state(self, current: Callable[[], OperatingState], force: bool = False) -> None:
        """Publish ``operating_state`` if it differs from the last one published.

        ``current`` is read under this publisher's lock, so that a thread holding an older
        state can never publish it after a newer one (a move's busy flag must not flicker).
        """
        with self._lock:
            state = current()
            if state == self._published and not force:
                return
            msg = self._cls["state"](
                state=state.state.value, is_homed=state.is_homed, is_busy=state.is_busy
            )
            msg.header.stamp = self._stamp()
            self._pubs["operating_state"].publish(msg)
            self._published = state
            if self._move_pending and not state.is_busy:
                self._move_pending = False
                reached = state.state is ArmState.ENABLED
                self._pubs["goal_reached"].publish(self._cls["std_msgs/Bool"](data=reached))

    def watch_move(self, motion: PsmMotion) -> None:
        """A move started: ``goal_reached`` follows when the arm is no longer busy."""
        with self._lock:
            self._move_pending = True
        self.state(motion.state, force=True)

    # --- state topics ---------------------------------------------------------------------------
    def _js(self, topic: str, names: list[str], sample: Any, stamp: Any, seq: int) -> None:
        msg = self._cls["sensor_msgs/JointState"](
            name=names,
            position=sample.position.tolist(),
            velocity=sample.velocity.tolist(),
            effort=sample.effort.tolist(),
        )
        msg.header.stamp, msg.header.seq = stamp, seq
        self._pubs[topic].publish(msg)

    def _wanted(self, *topics: str) -> bool:
        return any(self._pubs[t].get_num_connections() > 0 for t in topics)

    def publish(
        self, seq: int, snap: Snapshot, events: list[ArmEvent], state: Callable[[], OperatingState]
    ) -> None:
        """Publish one sample of every state topic, then the arm's events and state changes."""
        stamp = self._rospy.Time.now()
        self._js("measured_js", self._names, snap.measured, stamp, seq)
        self._js("setpoint_js", self._names, snap.setpoint, stamp, seq)
        self._js("jaw/measured_js", self._jaw_name, snap.jaw_measured, stamp, seq)
        self._js("jaw/setpoint_js", self._jaw_name, snap.jaw_setpoint, stamp, seq)
        if self.kin is not None:
            self._cartesian(snap, stamp, seq)
        for event in events:
            level = event.level if event.level in ("error", "warning") else "status"
            text = event.message
            self.say(level, text if text.startswith(f"{self.name}:") else f"{self.name}: {text}")
        self.state(state)

    def _pose(self, topic: str, t: np.ndarray, stamp: Any, seq: int) -> None:
        msg = self._cls["geometry_msgs/PoseStamped"]()
        msg.header.stamp, msg.header.seq, msg.header.frame_id = stamp, seq, f"{self.name}_base"
        pm.fill_pose(msg.pose, t)
        self._pubs[topic].publish(msg)

    def _cartesian(self, snap: Snapshot, stamp: Any, seq: int) -> None:
        kin = self.kin
        assert kin is not None
        q = snap.measured.position
        if self._wanted("measured_cp", "local/measured_cp"):
            t = kin.forward(q)
            self._pose("measured_cp", t, stamp, seq)
            self._pose("local/measured_cp", t, stamp, seq)
        if self._wanted("setpoint_cp", "local/setpoint_cp"):
            t = kin.forward(snap.setpoint.position)
            self._pose("setpoint_cp", t, stamp, seq)
            self._pose("local/setpoint_cp", t, stamp, seq)
        if not self._wanted(
            "measured_cv",
            "spatial/measured_cf",
            "body/measured_cf",
            "spatial/jacobian",
            "body/jacobian",
        ):
            return
        spatial, body = kin.spatial_jacobian(q), kin.body_jacobian(q)
        twist = self._cls["geometry_msgs/TwistStamped"]()
        twist.header.stamp, twist.header.seq, twist.header.frame_id = (
            stamp,
            seq,
            f"{self.name}_base",
        )
        pm.fill_twist(twist.twist, spatial @ snap.measured.velocity)
        self._pubs["measured_cv"].publish(twist)
        for frame, jac in (("spatial", spatial), ("body", body)):
            wrench = self._cls["geometry_msgs/WrenchStamped"]()
            wrench.header.stamp, wrench.header.seq = stamp, seq
            w = np.linalg.lstsq(jac.T, snap.measured.effort, rcond=None)[0]
            pm.fill_wrench(wrench.wrench, w)
            self._pubs[f"{frame}/measured_cf"].publish(wrench)
            msg = pm.jacobian_message(self._cls["std_msgs/Float64MultiArray"], self._dim, jac)
            self._pubs[f"{frame}/jacobian"].publish(msg)

    # --- services -------------------------------------------------------------------------------
    def serve_kinematics(self, motion: PsmMotion) -> list[Any]:
        """Advertise ``forward_kinematics`` / ``inverse_kinematics`` (and ``local/``)."""
        from app.backend.crtk.crtk_msgs import ensure_crtk_msgs

        ensure_crtk_msgs()
        from crtk_msgs import srv

        def fk(req: Any) -> Any:
            res = srv.QueryForwardKinematicsResponse()
            n = len(req.jp)
            if self.kin is None or not 0 < n <= len(self.kin.links):
                res.result, res.message = (
                    False,
                    f"{self.name}: forward_kinematics, expected 1 to {len(self._names)} joints, got {n}",
                )
                return res
            q = np.zeros(len(self.kin.links))
            q[:n] = req.jp
            pm.fill_pose(res.cp, self.kin.forward(q, count=n))
            res.result = True
            return res

        def ik(req: Any) -> Any:
            res = srv.QueryInverseKinematicsResponse()
            if self.kin is None:
                res.result, res.message = (
                    False,
                    f"{self.name}: inverse_kinematics, no tool kinematics",
                )
                return res
            try:
                goal = pm.read_pose(req.cp)
            except ValueError as exc:
                res.result, res.message = False, f"{self.name}: inverse_kinematics, {exc}"
                return res
            ref = (
                np.asarray(req.jp, float) if len(req.jp) == len(self._names) else motion.setpoint()
            )
            result = self.kin.inverse(goal, ref)
            res.jp, res.result = result.q.tolist(), result.ok
            res.message = "" if result.ok else f"{self.name}: inverse_kinematics, {result.message}"
            return res

        rospy = self._rospy
        return [
            rospy.Service(f"{self._ns}/{prefix}{name}", cls, fn)
            for prefix in ("", "local/")
            for name, cls, fn in (
                ("forward_kinematics", srv.QueryForwardKinematics, fk),
                ("inverse_kinematics", srv.QueryInverseKinematics, ik),
            )
        ]

    def close(self) -> None:
        """Unregister every publisher."""
        for pub in self._pubs.values():
            pub.unregister()
