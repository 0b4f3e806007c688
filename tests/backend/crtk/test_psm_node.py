"""The simulated PSM node speaks like a dVRK PSM: rates, latching, warnings, the PID fault."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.backend.crtk.msgconv import message_class

pytestmark = pytest.mark.ros


class Client:
    """Raw rospy access to one arm namespace, as a third-party CRTK client would have."""

    def __init__(self, rospy, ns: str, wire) -> None:
        self.rospy, self.ns = rospy, ns
        self.state = wire(f"/{ns}/operating_state", "crtk_msgs/OperatingState")
        self.measured = wire(f"/{ns}/measured_js")
        self.error = wire(f"/{ns}/error", "std_msgs/String")
        self.warning = wire(f"/{ns}/warning", "std_msgs/String")
        self.goal = wire(f"/{ns}/goal_reached", "std_msgs/Bool")
        self.cmd = rospy.Publisher(
            f"/{ns}/state_command", message_class("crtk_msgs/StringStamped"), queue_size=5
        )
        self.servo = rospy.Publisher(
            f"/{ns}/servo_jp", message_class("sensor_msgs/JointState"), queue_size=5
        )
        self.move = rospy.Publisher(
            f"/{ns}/move_jp", message_class("sensor_msgs/JointState"), queue_size=5
        )
        for pub in (self.cmd, self.servo, self.move):
            deadline = time.monotonic() + 3
            while pub.get_num_connections() == 0:
                assert time.monotonic() < deadline
                time.sleep(0.005)

    def last_state(self) -> dict | None:
        msgs = self.state.snapshot()
        return msgs[-1] if msgs else None

    def texts(self, wire) -> list[str]:
        return [m["data"] for m in wire.snapshot()]

    def close(self) -> None:
        for pub in (self.cmd, self.servo, self.move):
            pub.unregister()


@pytest.fixture
def connect(ros_node, arm_ns, wire):
    """``connect()`` after the node is up -> a connected :class:`Client`."""
    made: list[Client] = []

    def make() -> Client:
        made.append(Client(ros_node, arm_ns, wire))
        return made[-1]

    yield make
    for c in made:
        c.close()


def ready(client, wait_until) -> None:
    client.cmd.publish(string="enable")
    assert wait_until(lambda: (client.last_state() or {}).get("state") == "ENABLED")
    client.cmd.publish(string="home")
    assert wait_until(
        lambda: (client.last_state() or {}).get("is_homed") and not client.last_state()["is_busy"]
    )


def test_joint_states_stream_in_order_and_the_state_is_latched(psm, connect, wait_until) -> None:
    """The stream keeps coming, in publish order with rising stamps; the rate itself is a
    figure of ``ddpmi bench crtk`` (``measured_js_hz``), not a test threshold."""
    node = psm()
    client = connect()
    assert node.config.rate_hz == 100.0  # the dVRK's default period, 10 ms
    assert wait_until(lambda: client.last_state() is not None)
    assert client.last_state()["state"] == "DISABLED"  # latched: received although published before
    n0 = len(client.measured.snapshot())
    assert wait_until(lambda: len(client.measured.snapshot()) >= n0 + 50, 60.0)
    msgs = client.measured.snapshot()[n0:]
    seqs = [m["header"]["seq"] for m in msgs]
    stamps = [m["header"]["stamp"]["secs"] + 1e-9 * m["header"]["stamp"]["nsecs"] for m in msgs]
    assert all(b > a for a, b in zip(seqs, seqs[1:], strict=False))
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)) and stamps[0] > 0
    assert len(msgs[-1]["name"]) == 8


def test_servo_before_ready_warns_like_the_dvrk(psm, connect, arm_ns, wait_until) -> None:
    node = psm()
    client = connect()
    client.servo.publish(position=[0.0] * 8)
    assert wait_until(lambda: "PSM1: servo_jp, arm not ready" in client.texts(client.warning))
    ready(client, wait_until)
    client.servo.publish(position=[0.0] * 6)
    assert wait_until(
        lambda: "PSM1: servo_jp, expected 8 joints, got 6" in client.texts(client.warning)
    )
    assert node.counters["ignored"] == 1


def test_a_setpoint_jump_faults_with_the_pid_message(psm, connect, wait_until) -> None:
    node = psm()
    client = connect()
    ready(client, wait_until)
    q = np.array(client.measured.snapshot()[-1]["position"])
    q[4] += 0.2  # beyond the wrist joint's 0.15 rad tolerance
    client.servo.publish(position=q.tolist())
    assert wait_until(lambda: (client.last_state() or {}).get("state") == "FAULT")
    assert wait_until(  # another topic than the state: ROS does not order the two
        lambda: (
            "PSM1: received [PSM1_PID: tracking error, mask (00001000)]"
            in client.texts(client.error)
        )
    )
    assert node.counters["faults"] == 1
    client.servo.publish(position=q.tolist())  # ignored while in FAULT
    client.cmd.publish(string="enable")
    assert wait_until(
        lambda: client.last_state()["state"] == "ENABLED" and not client.last_state()["is_homed"]
    )


def test_move_jp_reports_busy_and_goal_reached(psm, connect, wait_until) -> None:
    psm()
    client = connect()
    ready(client, wait_until)
    goal = np.array(client.measured.snapshot()[-1]["position"])
    goal[3] += 0.3  # roll
    client.move.publish(position=goal.tolist())
    assert wait_until(lambda: [m["data"] for m in client.goal.snapshot()] == [True])
    assert any(m["is_busy"] for m in client.state.snapshot())
    assert wait_until(lambda: abs(client.measured.snapshot()[-1]["position"][3] - goal[3]) < 1e-3)


def test_pause_resume_and_invalid_commands(psm, connect, wait_until) -> None:
    psm()
    client = connect()
    ready(client, wait_until)
    client.cmd.publish(string="pause")
    assert wait_until(lambda: client.last_state()["state"] == "PAUSED")
    client.cmd.publish(string="resume")
    assert wait_until(lambda: client.last_state()["state"] == "ENABLED")
    client.cmd.publish(string="dance")
    assert wait_until(
        lambda: "PSM1: state_command, invalid command 'dance'" in client.texts(client.warning)
    )
