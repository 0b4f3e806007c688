"""session.mcap opens with the standard mcap reader, every ROS 2 message decodes, the
recorded values are the input values bit for bit, the arm topics hold the PSM's joints."""

from __future__ import annotations

import hashlib
import json

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from app.backend.recording import msgdefs as md
from app.backend.recording.manifest import MCAP_FILE
from app.backend.recording.synthetic import PSM_JOINT_NAMES

TOPICS = {
    "/PSM1/measured_js",
    "/PSM1/setpoint_js",
    "/PSM1/servo_jp",
    "/ddpmi/measured_js",
    "/ddpmi/setpoint_js",
    "/ddpmi/servo_jp",
    "/camera/image/compressed",
    "/ddpmi/features",
    "/ddpmi/target",
    "/ddpmi/error",
    "/ddpmi/jacobian",
    "/ddpmi/phase",
    "/ddpmi/events",
}


def _decoded(recorded) -> dict[str, list]:
    out: dict[str, list] = {}
    with open(recorded.directory / MCAP_FILE, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros in reader.iter_decoded_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message, ros))
    return out


def _same(a, b) -> bool:
    """Bit-for-bit equality of float64 arrays (NaN payloads included)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.all(a.view(np.uint64) == b.view(np.uint64)))


def test_summary_has_exactly_the_contract_topics_and_counts(recorded) -> None:
    with open(recorded.directory / MCAP_FILE, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None, "a cleanly closed MCAP has a summary"
    topics = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    assert set(topics) == TOPICS
    assert topics["/PSM1/measured_js"] == "sensor_msgs/msg/JointState"
    assert topics["/camera/image/compressed"] == "sensor_msgs/msg/CompressedImage"
    counts = {
        summary.channels[k].topic: v for k, v in summary.statistics.channel_message_counts.items()
    }
    assert all(counts[t] == 200 for t in TOPICS - {"/ddpmi/events"})
    assert counts["/ddpmi/events"] == 2


def test_ros2_messages_decode_to_the_input_bit_for_bit(recorded) -> None:
    dec = _decoded(recorded)
    steps = recorded.steps
    for topic, field in (
        ("/ddpmi/measured_js", "theta"),
        ("/ddpmi/setpoint_js", "theta_ref"),
        ("/ddpmi/servo_jp", "theta_cmd"),
    ):
        assert [m.sequence for m, _ in dec[topic]] == [s.step for s in steps]
        for (_, ros), s in zip(dec[topic], steps, strict=True):
            assert list(ros.name) == list(recorded.meta.joint_names)
            assert _same(ros.position, getattr(s, field))
    for (_, jac), (_, feat), (_, err), s in zip(
        dec["/ddpmi/jacobian"], dec["/ddpmi/features"], dec["/ddpmi/error"], steps, strict=True
    ):
        assert _same(np.reshape(jac.data, (jac.rows, jac.cols)), s.jacobian)
        assert _same(jac.dtheta, s.dtheta) and jac.updated == s.jacobian_updated
        assert _same(np.stack([feat.u, feat.v], 1), s.points)  # NaN where invalid
        assert list(feat.valid) == s.points_valid.tolist()
        assert _same(feat.gamma, s.gamma) and feat.step == s.step and feat.t_s == s.t_s
        assert _same([err.ede, err.ymm], [s.ede, s.ymm])
        assert _same(err.error, s.gamma - s.gamma_d)


def test_arm_topics_hold_every_psm_joint_under_the_dvrk_names(recorded) -> None:
    dec = _decoded(recorded)
    for topic, kind in (("/PSM1/measured_js", "measured"), ("/PSM1/setpoint_js", "setpoint")):
        assert [m.sequence for m, _ in dec[topic]] == [s.step for s in recorded.steps]
        for (_, ros), s in zip(dec[topic], recorded.steps, strict=True):
            want = getattr(s.arm_joints, kind)
            assert tuple(ros.name) == PSM_JOINT_NAMES
            assert _same(ros.position, want.position)
            assert _same(ros.velocity, want.velocity if want.velocity is not None else [])
    servo = dec["/PSM1/servo_jp"]
    assert len(servo) == len(recorded.steps)
    for (_, ros), s in zip(servo, recorded.steps, strict=True):
        assert tuple(ros.name) == PSM_JOINT_NAMES
        assert _same(ros.position, s.arm_joints.servo.position)


def test_every_stamp_is_on_one_clock_the_hosts_wall_time(recorded) -> None:
    dec = _decoded(recorded)
    for topic, messages in dec.items():
        for msg, ros in messages:
            stamp = ros.header.stamp.sec * 1_000_000_000 + ros.header.stamp.nanosec
            assert stamp == msg.log_time, topic  # wall time of the step (or of the event)
    for (_, img), (_, feat), s in zip(
        dec["/camera/image/compressed"], dec["/ddpmi/features"], recorded.steps, strict=True
    ):
        assert img.format == "jpeg" and bytes(img.data[:2]) == b"\xff\xd8"
        assert feat.frame_stamp_s == s.frame.stamp_s  # the camera's own clock, in the body
    for (_, ph), s in zip(dec["/ddpmi/phase"], recorded.steps, strict=True):
        assert ph.arm_stamp_s == s.arm_joints.measured.stamp_s  # the arm's own clock


def test_events_attachments_and_metadata(recorded) -> None:
    dec = _decoded(recorded)
    events = [ros for _, ros in dec["/ddpmi/events"]]
    assert [e.kind for e in events] == ["goal", "params"]
    assert json.loads(events[1].data_json)["beta"] == 0.8 + 1e-17 * 100  # exact float
    with open(recorded.directory / MCAP_FILE, "rb") as f:
        reader = make_reader(f)
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert json.loads(attachments["config.json"]) == recorded.meta.config
    assert attachments["scene.toml"].decode() == recorded.meta.scene_text
    assert json.loads(attachments["session_meta.json"])["seed"] == recorded.meta.seed
    assert metadata["session"]["robot"] == "synthetic"
    assert json.loads(metadata["session"]["versions"])["rerun-sdk"] == "0.41.0"


def test_manifest_describes_the_session(recorded) -> None:
    m = json.loads((recorded.directory / "manifest.json").read_text())
    assert (m["robot"], m["scene"], m["seed"], m["method"]) == ("synthetic", "free", 7, "ddpmi")
    assert m["parameters"] == recorded.meta.config
    assert m["outcome"] == {"status": "test", "converged": False, "steps": 200}
    assert m["end_time_s"] >= m["start_time_s"] and m["start_time"].endswith("Z")
    assert m["software"]["mcap-ros2-support"] == "0.6.0"
    st = m["stats"]
    assert st["steps_written"] == 200 and st["frames_written"] == 200
    assert st["steps_dropped"] == 0 and st["mcap_complete"] is True
    assert st["mcap_flushes"] >= 1 and st["mcap_flush_ms_total"] >= 0.0


def test_clean_close_gives_complete_and_each_files_size_and_sha256(recorded) -> None:
    m = json.loads((recorded.directory / "manifest.json").read_text())
    assert m["format_version"] == 2 and m["complete"] is True and m["cut"] is None
    assert not (recorded.directory / "manifest.json.tmp").exists()  # written atomically
    for role, name in (("mcap", "session.mcap"), ("rrd", "session.rrd")):
        entry = m["files"][role]
        data = (recorded.directory / name).read_bytes()
        assert entry == {
            "name": name,
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
        }
    assert recorded.directory.name.endswith("-synthetic-free")


def test_message_definitions_are_complete_ros2_text() -> None:
    """Every definition carries its dependencies (what other ROS 2 tools need to decode)."""
    for typ in (
        md.JOINT_STATE,
        md.COMPRESSED_IMAGE,
        md.FEATURES,
        md.TARGET,
        md.ERROR,
        md.JACOBIAN,
        md.PHASE,
        md.EVENT,
    ):
        assert "MSG: std_msgs/Header" in typ.definition
        assert "MSG: builtin_interfaces/Time" in typ.definition
