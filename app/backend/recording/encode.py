"""Turn a :class:`StepRecord` into the ROS 2 messages of ``session.mcap`` (plain dicts).

One clock (docs/recordings.md, "Clocks"): every ``header.stamp`` and every MCAP
``log_time`` is Unix wall time of the recording host, and ``header.stamp == log_time``:
per-step messages carry the step's wall time (when the engine had the data), events their
own wall time. The sources' own clocks are kept in bodies: the camera's capture stamp in
``/ddpmi/features.frame_stamp_s``, the arm's ``measured_js`` stamp in
``/ddpmi/phase.arm_stamp_s``. ``sequence`` is the step index. All floats are float64.
"""

from __future__ import annotations

import json
import math
from typing import Any, NamedTuple

import numpy as np

from app.backend.engine.telemetry import SessionEvent, StepRecord
from app.backend.recording import msgdefs as md
from app.interfaces.arm import JointState


class Outgoing(NamedTuple):
    """One message to write."""

    topic: str
    """Topic name, e.g. ``/PSM1/measured_js``."""
    type: md.MsgType
    """Its ROS 2 type."""
    message: dict[str, Any]
    """The message as nested dicts."""
    log_time_ns: int
    """MCAP log time, ns since the Unix epoch."""
    sequence: int
    """MCAP sequence number (the control step)."""


def to_ns(t_s: float) -> int:
    """Seconds to integer nanoseconds; non-finite times map to 0."""
    return round(t_s * 1e9) if math.isfinite(t_s) else 0


def stamp(t_s: float) -> dict[str, int]:
    """``builtin_interfaces/Time`` of ``t_s`` seconds (0 for non-finite input)."""
    ns = to_ns(t_s)
    sec, nanosec = divmod(ns, 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def _header(t_s: float, frame_id: str = "") -> dict[str, Any]:
    return {"stamp": stamp(t_s), "frame_id": frame_id}


def _floats(a: np.ndarray | None) -> list[float]:
    return [] if a is None else np.asarray(a, dtype=np.float64).reshape(-1).tolist()


def _joint_state(t_s: float, names: tuple[str, ...], q: np.ndarray) -> dict[str, Any]:
    return {
        "header": _header(t_s),
        "name": list(names),
        "position": _floats(q),
        "velocity": [],
        "effort": [],
    }


def _arm_state(t_s: float, js: JointState) -> dict[str, Any]:
    msg = _joint_state(t_s, tuple(js.name), js.position)
    msg["velocity"], msg["effort"] = _floats(js.velocity), _floats(js.effort)
    return msg


def arm_messages(rec: StepRecord, arm: md.ArmTopics) -> list[Outgoing]:
    """``/<arm>/measured_js``, ``setpoint_js`` and (when a command went out) ``servo_jp``;
    nothing when the record does not know the arm's joints."""
    joints = rec.arm_joints
    if joints is None:
        return []
    wall, t_ns, seq = rec.wall_time_s, to_ns(rec.wall_time_s), rec.step
    out = [
        Outgoing(arm.measured_js, md.JOINT_STATE, _arm_state(wall, joints.measured), t_ns, seq),
        Outgoing(arm.setpoint_js, md.JOINT_STATE, _arm_state(wall, joints.setpoint), t_ns, seq),
    ]
    if joints.servo is not None:
        msg = _arm_state(wall, joints.servo)
        out.append(Outgoing(arm.servo_jp, md.JOINT_STATE, msg, t_ns, seq))
    return out


def _contact(flag: bool | None) -> int:
    return -1 if flag is None else int(bool(flag))


def step_messages(
    rec: StepRecord, joint_names: tuple[str, ...], marker_names: tuple[str, ...], arm: md.ArmTopics
) -> list[Outgoing]:
    """The per-step messages of ``rec`` (the camera image is written separately).

    Args:
        rec: the step.
        joint_names: names of the ``n`` controlled inputs.
        marker_names: names of the ``M`` points (padded with ``p<i>`` when shorter).
        arm: the arm's topic names.

    Returns:
        Messages for the arm topics (:func:`arm_messages`), the inputs
        (:data:`.msgdefs.INPUT_TOPICS`) and ``/ddpmi/{features,target,error,jacobian,phase}``.
    """
    t_ns, wall, seq = to_ns(rec.wall_time_s), rec.wall_time_s, rec.step
    base = {"step": rec.step, "t_s": float(rec.t_s)}
    pts = np.asarray(rec.points, dtype=np.float64).reshape(-1, 2)
    names = [marker_names[i] if i < len(marker_names) else f"p{i}" for i in range(len(pts))]
    truth = None if rec.true_points is None else np.asarray(rec.true_points).reshape(-1, 2)
    frame = rec.frame
    features = {
        "header": _header(wall, "camera"),
        **base,
        "name": names,
        "u": pts[:, 0].tolist(),
        "v": pts[:, 1].tolist(),
        "valid": [bool(x) for x in np.asarray(rec.points_valid).reshape(-1)],
        "true_u": [] if truth is None else truth[:, 0].tolist(),
        "true_v": [] if truth is None else truth[:, 1].tolist(),
        "gamma": _floats(rec.gamma),
        "frame_index": -1 if frame is None else int(frame.index),
        "frame_stamp_s": math.nan if frame is None else float(frame.stamp_s),
    }
    gamma, gamma_d = _floats(rec.gamma), _floats(rec.gamma_d)
    # e = Γ − Γd, the sign convention of app.control.features.feature_error
    same = len(gamma) == len(gamma_d)
    error = (np.asarray(gamma) - np.asarray(gamma_d)).tolist() if same else []
    jac = np.asarray(rec.jacobian, dtype=np.float64)
    jac = jac.reshape(1, -1) if jac.ndim == 1 else jac
    inputs = md.INPUT_TOPICS
    arm_stamp = rec.arm_joints.measured.stamp_s if rec.arm_joints is not None else math.nan
    out = [
        (inputs.measured_js, md.JOINT_STATE, _joint_state(wall, joint_names, rec.theta)),
        (inputs.setpoint_js, md.JOINT_STATE, _joint_state(wall, joint_names, rec.theta_ref)),
        (inputs.servo_jp, md.JOINT_STATE, _joint_state(wall, joint_names, rec.theta_cmd)),
        (md.FEATURES_TOPIC, md.FEATURES, features),
        (
            md.TARGET_TOPIC,
            md.TARGET,
            {"header": _header(wall), **base, "goal_kind": rec.goal_kind, "gamma_d": gamma_d},
        ),
        (
            md.ERROR_TOPIC,
            md.ERROR,
            {
                "header": _header(wall),
                **base,
                "error": error,
                "ede": float(rec.ede),
                "ymm": float(rec.ymm),
            },
        ),
        (
            md.JACOBIAN_TOPIC,
            md.JACOBIAN,
            {
                "header": _header(wall),
                **base,
                "rows": int(jac.shape[0]),
                "cols": int(jac.shape[1]),
                "data": jac.reshape(-1).tolist(),
                "updated": bool(rec.jacobian_updated),
                "dtheta": _floats(rec.dtheta),
                "controller_status": rec.controller_status,
            },
        ),
        (
            md.PHASE_TOPIC,
            md.PHASE,
            {
                "header": _header(wall),
                **base,
                "phase": str(rec.phase),
                "state": str(rec.state),
                "mode": rec.mode,
                "loop_hz": float(rec.loop_hz),
                "contact_true": _contact(rec.contact_true),
                "arm_stamp_s": float(arm_stamp),
            },
        ),
    ]
    msgs = [Outgoing(topic, typ, msg, t_ns, seq) for topic, typ, msg in out]
    return arm_messages(rec, arm) + msgs


def image_message(rec: StepRecord, jpeg: bytes) -> Outgoing:
    """``/camera/image/compressed`` for the step's frame, JPEG bytes already encoded."""
    assert rec.frame is not None
    msg = {"header": _header(rec.wall_time_s, "camera"), "format": "jpeg", "data": jpeg}
    return Outgoing(md.CAMERA_TOPIC, md.COMPRESSED_IMAGE, msg, to_ns(rec.wall_time_s), rec.step)


def event_message(ev: SessionEvent, wall_time_s: float) -> Outgoing:
    """``/ddpmi/events`` for one event (its data as exact JSON: floats keep every bit)."""
    msg = {
        "header": _header(wall_time_s),
        "step": int(ev.step),
        "t_s": float(ev.t_s),
        "kind": ev.kind,
        "level": ev.level,
        "message": ev.message,
        "data_json": json.dumps(ev.data, allow_nan=True, default=_json_default),
    }
    return Outgoing(md.EVENTS_TOPIC, md.EVENT, msg, to_ns(wall_time_s), int(ev.step))


def _json_default(obj: Any) -> Any:
    """numpy scalars and arrays in event data become plain JSON values."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple | set | frozenset):
        return list(obj)
    return str(obj)
