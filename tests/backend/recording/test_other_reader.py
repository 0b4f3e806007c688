"""session.mcap read by a second, independent implementation: rosbags' own MCAP reader, ROS 2
message parser and CDR decoder (nothing of the ``mcap`` / ``mcap-ros2-support`` stack that
writes it), so a format slip in our definitions or encoding cannot pass unnoticed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.backend.recording.manifest import MCAP_FILE
from app.backend.recording.synthetic import PSM_JOINT_NAMES

rosbags_highlevel = pytest.importorskip("rosbags.highlevel")
rosbags_typesys = pytest.importorskip("rosbags.typesys")


def _read_all(path) -> dict[str, list]:
    """Every message of every topic, decoded by rosbags with the definitions in the file."""
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.EMPTY)
    out: dict[str, list] = {}
    with rosbags_highlevel.AnyReader([path], default_typestore=store) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append((log_time, msg))
    assert {t: len(v) for t, v in out.items()} == counts, "every message was decoded"
    return out


def test_rosbags_decodes_every_message_of_every_topic(recorded) -> None:
    dec = _read_all(recorded.directory / MCAP_FILE)
    steps = recorded.steps
    assert len(dec) == 13 and all(len(dec[t]) == len(steps) for t in dec if t != "/ddpmi/events")
    for (_, js), s in zip(dec["/PSM1/measured_js"], steps, strict=True):
        assert tuple(js.name) == PSM_JOINT_NAMES
        assert np.array_equal(js.position, s.arm_joints.measured.position)
        assert np.array_equal(js.velocity, s.arm_joints.measured.velocity)
    for (_, js), s in zip(dec["/ddpmi/servo_jp"], steps, strict=True):
        assert tuple(js.name) == recorded.meta.joint_names
        assert np.array_equal(js.position, s.theta_cmd)
    for (t, jac), (_, feat), s in zip(
        dec["/ddpmi/jacobian"], dec["/ddpmi/features"], steps, strict=True
    ):
        assert t == round(s.wall_time_s * 1e9) and jac.step == s.step
        assert np.array_equal(np.reshape(jac.data, (jac.rows, jac.cols)), s.jacobian)
        assert list(feat.name) == list(recorded.meta.marker_names)
        assert np.array_equal(feat.u, s.points[:, 0], equal_nan=True)
        assert feat.frame_index == s.frame.index
    images = [img for _, img in dec["/camera/image/compressed"]]
    assert all(i.format == "jpeg" and bytes(i.data[:2]) == b"\xff\xd8" for i in images)
    phases = [p for _, p in dec["/ddpmi/phase"]]
    assert [p.phase for p in phases] == [s.phase.value for s in steps]
    assert all(math.isfinite(p.loop_hz) for p in phases)
    kinds = [e.kind for _, e in dec["/ddpmi/events"]]
    assert kinds == ["goal", "params"]
