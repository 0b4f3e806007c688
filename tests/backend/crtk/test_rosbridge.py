"""The rosbridge v2 server (raw protocol) and CrtkArm's rosbridge transport through it."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from app.backend.crtk.config import CrtkConfig
from app.backend.crtk.crtk_arm import CrtkArm
from app.backend.crtk.transport_rosbridge import _for_wire

pytestmark = pytest.mark.ros


def test_ros2_wire_form() -> None:
    msg = {
        "header": {"seq": 3, "stamp": {"secs": 5, "nsecs": 7}, "frame_id": ""},
        "data": b"\x01\x02",
    }
    assert _for_wire(msg, ros2=True) == {
        "header": {"stamp": {"sec": 5, "nanosec": 7}, "frame_id": ""},
        "data": "AQI=",
    }
    assert _for_wire(msg, ros2=False)["header"]["stamp"] == {"secs": 5, "nsecs": 7}


class Raw:
    """A bare WebSocket client speaking rosbridge v2 JSON."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(url)

    def send(self, **msg) -> None:
        self.ws.send(json.dumps(msg))

    def recv(self, timeout_s: float = 3.0) -> dict:
        return json.loads(self.ws.recv(timeout=timeout_s))

    def recv_op(self, op: str, timeout_s: float = 3.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while True:
            msg = self.recv(max(0.01, deadline - time.monotonic()))
            if msg["op"] == op:
                return msg

    def close(self) -> None:
        self.ws.close()


def test_subscribe_latch_publish_unsubscribe(rosbridge, ros_node, arm_ns, wire, wait_until) -> None:
    from app.backend.crtk.msgconv import message_class

    topic = f"/{arm_ns}/status"
    latched = ros_node.Publisher(topic, message_class("std_msgs/String"), queue_size=1, latch=True)
    latched.publish(data="hello")
    a, b = Raw(rosbridge.url), Raw(rosbridge.url)
    try:
        a.send(op="subscribe", id="s1", topic=topic, type="std_msgs/String")
        assert a.recv_op("publish")["msg"] == {"data": "hello"}
        b.send(op="subscribe", id="s2", topic=topic, type="std_msgs/msg/String")  # ROS 2 type form
        assert b.recv_op("publish")["msg"] == {"data": "hello"}  # latched for a late subscriber too
        out = wire(f"/{arm_ns}/chatter", "std_msgs/String")
        a.send(op="advertise", id="a1", topic=f"/{arm_ns}/chatter", type="std_msgs/String")
        assert wait_until(lambda: f"/{arm_ns}/chatter" in rosbridge._pubs)
        out.wait_connected(rosbridge._pubs[f"/{arm_ns}/chatter"][0])
        a.send(op="publish", topic=f"/{arm_ns}/chatter", msg={"data": "from ws"})
        assert wait_until(lambda: [m["data"] for m in out.snapshot()] == ["from ws"])
        b.send(op="unsubscribe", id="s2", topic=topic)
        time.sleep(0.1)
        latched.publish(data="again")
        assert a.recv_op("publish")["msg"] == {"data": "again"}
        with pytest.raises(TimeoutError):
            b.recv_op("publish", timeout_s=0.3)
    finally:
        a.close()
        b.close()
        latched.unregister()


def test_bad_messages_get_a_status_and_publish_nothing(rosbridge, arm_ns, wire, wait_until) -> None:
    c = Raw(rosbridge.url)
    topic = f"/{arm_ns}/chatter"
    out = wire(topic, "std_msgs/String")
    try:
        c.send(op="advertise", id="a", topic=topic, type="std_msgs/String")
        assert wait_until(lambda: topic in rosbridge._pubs)
        out.wait_connected(rosbridge._pubs[topic][0])
        c.send(op="publish", topic=topic, msg={"date": "typo"})
        assert "std_msgs/String has no field 'date'" in c.recv_op("status")["msg"]
        c.send(op="subscribe", topic=topic, type="no_pkg/Nothing")
        assert "unknown message type" in c.recv_op("status")["msg"]
        c.ws.send("not json")
        assert "not a rosbridge message" in c.recv_op("status")["msg"]
        c.send(op="call_service", service="/x")
        assert "not supported" in c.recv_op("status")["msg"]
        time.sleep(0.1)
        assert out.snapshot() == []
    finally:
        c.close()


def test_crtk_arm_through_rosbridge(psm, rosbridge, arm_ns, wire, wait_until) -> None:
    psm(joint_names="outer")
    b = CrtkArm(
        CrtkConfig(
            arm=arm_ns, transport="rosbridge", rosbridge_url=rosbridge.url, connect_timeout_s=5.0
        )
    )
    try:
        assert b.full_joint_names[0] == "outer_yaw"
        b.enable()
        b.home()
        sent = wire(f"/{arm_ns}/servo_jp")
        assert wait_until(lambda: f"/{arm_ns}/servo_jp" in rosbridge._pubs)
        sent.wait_connected(rosbridge._pubs[f"/{arm_ns}/servo_jp"][0])
        goal = np.array([0.2, 0.1, -0.1])
        for _ in range(20):
            b.servo_jp(goal)
            time.sleep(0.02)
        assert wait_until(lambda: np.allclose(b.measured_js().position, goal, atol=1e-3))
        msgs = np.array([m["position"] for m in sent.snapshot()])
        assert len(msgs) == b.counters["sent"] > 0
        np.testing.assert_array_equal(msgs[:, 4], msgs[:, 7])
        assert b.move_jp(np.zeros(3)).wait(5.0)
        b.disable()
    finally:
        b.close()


def test_a_dropped_rosbridge_holds_then_resumes(psm, ros_node, arm_ns, wait_until) -> None:
    from app.backend.crtk.simulated.master import free_port
    from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer

    psm()
    port = free_port()
    server = RosbridgeServer(port=port).start()
    b = CrtkArm(CrtkConfig(arm=arm_ns, transport="rosbridge", rosbridge_url=server.url))
    try:
        b.enable()
        b.home()
        server.close()  # the server (or the network) goes away
        time.sleep(0.2)
        b.servo_jp(b.setpoint_js().position)
        assert b.counters["held"] == 1 and b.counters["sent"] == 0
        server = RosbridgeServer(port=port).start()
        fresh = lambda: time.monotonic() - b.measured_js_full().received_s < 0.05  # noqa: E731
        assert wait_until(fresh, timeout_s=15.0)  # roslibpy reconnects and re-subscribes
        assert wait_until(
            lambda: b.servo_jp(b.setpoint_js().position) or b.counters["sent"] > 0, 5.0
        )
        messages = [e.message for e in b.drain_events()]
        assert any("stale feedback" in m for m in messages) and any(
            "streaming resumed" in m for m in messages
        )
    finally:
        b.close()
        server.close()
