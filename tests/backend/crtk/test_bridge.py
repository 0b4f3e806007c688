"""CrtkArm over ROS 1 against the simulated PSM node on a real (in-process) master."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.backend.crtk.config import CrtkConfig, SafetyConfig
from app.backend.crtk.crtk_arm import CrtkArm
from app.backend.crtk.jointmap import load_joint_map
from app.interfaces.arm import Arm, ArmFault, ArmState

pytestmark = pytest.mark.ros

SNAKE = load_joint_map("snake5mm")


@pytest.fixture
def bridge(ros_node, arm_ns):
    arms: list[CrtkArm] = []

    def make(**kw) -> CrtkArm:
        arm = CrtkArm(
            CrtkConfig(arm=kw.pop("arm", arm_ns), connect_timeout_s=kw.pop("timeout", 3.0), **kw)
        )
        arms.append(arm)
        return arm

    yield make
    for arm in arms:
        arm.close()


def ready(b: CrtkArm) -> CrtkArm:
    b.enable()
    b.home()
    return b


def stream(b: CrtkArm, q, n: int, hz: float = 50.0) -> None:
    for _ in range(n):
        b.servo_jp(np.asarray(q, float))
        time.sleep(1.0 / hz)


def test_enable_home_servo_round_trip(psm, bridge, arm_ns, wire, wait_until) -> None:
    psm()
    b = bridge()
    assert isinstance(b, Arm)
    assert b.joint_names == ("wrist_pitch", "wrist_yaw", "roll")
    assert b.operating_state().state is ArmState.DISABLED
    ready(b)
    assert b.operating_state().ready
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    goal = np.array([0.3, -0.2, 0.5])
    stream(b, goal, 40)
    assert wait_until(lambda: np.allclose(b.measured_js().position, goal, atol=1e-3))
    np.testing.assert_allclose(b.setpoint_js().position, goal, atol=1e-12)
    msgs = sent.snapshot()
    assert msgs and all(m["name"] == list(SNAKE.names()) for m in msgs)
    assert all(len(m["position"]) == 8 for m in msgs)  # always the full vector
    full = b.measured_js_full()
    np.testing.assert_allclose(full.position[:3], SNAKE.home[:3])  # yaw, pitch, insertion held
    assert (
        b.counters["sent"] + b.counters["held"] == 40
    )  # held: feedback delayed past 50 ms by load


def test_a_step_beyond_the_clip_is_never_sent(psm, bridge, arm_ns, wire) -> None:
    psm()
    b = ready(bridge())
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    start = b.setpoint_js_full().position
    stream(b, [5.0, -5.0, 2.0], 30, hz=15.0)  # far beyond one step, the wrist beyond its limits
    held = b.counters["held"]  # a loaded machine may delay feedback past 50 ms: then it holds
    assert b.counters["sent"] + held == 30 and b.counters["sent"] >= 20
    msgs = [np.array(m["position"]) for m in sent.wait_count(b.counters["sent"])]
    assert len(msgs) == b.counters["sent"]
    steps = np.abs(np.diff(np.vstack([start, *msgs]), axis=0))
    assert np.all(steps <= SNAKE.max_step + 1e-12)
    assert np.all(np.vstack(msgs) <= SNAKE.upper + 1e-12) and np.all(
        np.vstack(msgs) >= SNAKE.lower - 1e-12
    )
    np.testing.assert_allclose(
        msgs[-1][4], SNAKE.upper[4]
    )  # wrist pitch reached its limit, no further
    assert b.counters["step_clipped"] > 0 and b.counters["limit_clipped"] > 0


def test_snake_pairs_stay_equal_on_the_wire(psm, bridge, arm_ns, wire) -> None:
    psm()
    b = ready(bridge())
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    rng = np.random.default_rng(3)
    q = b.setpoint_js().position
    for _ in range(40):
        q = q + rng.uniform(-0.05, 0.05, 3)
        b.servo_jp(q)
        time.sleep(0.01)
    msgs = np.array([m["position"] for m in sent.wait_count(b.counters["sent"])])
    assert len(msgs) == b.counters["sent"] >= 30
    np.testing.assert_array_equal(msgs[:, 4], msgs[:, 7])  # wrist_pitch1 == wrist_pitch2
    np.testing.assert_array_equal(msgs[:, 5], msgs[:, 6])  # wrist_yaw1 == wrist_yaw2


def test_outer_joint_names_are_detected_and_spoken(psm, bridge, arm_ns, wire) -> None:
    psm(joint_names="outer")
    b = ready(bridge())
    assert b.full_joint_names[0] == "outer_yaw"
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    stream(b, [0.1, 0.0, 0.0], 3)
    assert sent.wait_count(3)[-1]["name"] == list(SNAKE.names("outer"))


def test_a_fixed_naming_style_or_a_wrong_tool_is_refused(psm, bridge, arm_ns) -> None:
    psm(joint_names="outer")
    with pytest.raises(ArmFault, match="do not match the joint map") as err:
        bridge(joint_names="plain")
    assert "wrist_pitch1" in str(err.value) and "outer_wrist_pitch1" in str(err.value)
    other = f"{arm_ns}_8mm"
    psm(joint_map="needle_driver8mm", ns=other)  # a 6-joint tool where the map wants 8
    with pytest.raises(ArmFault, match="Wrong tool, wrong joint map"):
        bridge(arm=other)


def test_no_arm_gives_a_clear_error(bridge, arm_ns) -> None:
    with pytest.raises(ArmFault, match="no measured_js, setpoint_js, operating_state"):
        bridge(timeout=0.3)


def test_servo_is_ignored_until_ready_and_bad_input_is_rejected(psm, bridge, arm_ns, wire) -> None:
    psm()
    b = bridge()
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    b.servo_jp(np.array([0.1, 0.0, 0.0]))
    assert b.counters["ignored"] == 1
    assert any("servo_jp ignored: arm not ready" in e.message for e in b.drain_events())
    ready(b)
    for bad in ([np.nan, 0.0, 0.0], [0.1, 0.2]):
        with pytest.raises(ValueError):
            b.servo_jp(np.array(bad))
    time.sleep(0.1)
    assert sent.snapshot() == []


def test_fault_stops_streaming_and_is_never_cleared_by_itself(
    psm, bridge, arm_ns, ros_node, wire, wait_until
) -> None:
    from app.backend.crtk.msgconv import message_class

    node = psm()
    b = ready(bridge())
    sent = wire(f"/{arm_ns}/servo_jp")
    sent.wait_connected(b._pub["servo_jp"])
    # someone else commands a jump: the PID's tracking-error fault
    rogue = ros_node.Publisher(
        f"/{arm_ns}/servo_jp", message_class("sensor_msgs/JointState"), queue_size=1
    )
    jump = b.setpoint_js_full().position.copy()
    jump[3] += 0.5
    rogue.publish(position=jump.tolist())
    assert wait_until(lambda: b.operating_state().state is ArmState.FAULT)
    assert node.counters["faults"] == 1
    assert wait_until(lambda: any("tracking error" in e.message for e in b.events._events))
    n_before = len(sent.snapshot())
    b.servo_jp(b.setpoint_js().position)
    # the operator re-enables and homes the arm from elsewhere: the bridge still refuses
    cmd = ros_node.Publisher(
        f"/{arm_ns}/state_command", message_class("crtk_msgs/StringStamped"), queue_size=5
    )
    assert wait_until(lambda: cmd.get_num_connections() > 0)
    cmd.publish(string="enable")
    assert wait_until(lambda: b.operating_state().state is ArmState.ENABLED)
    cmd.publish(string="home")
    assert wait_until(lambda: b.operating_state().ready)
    b.servo_jp(b.setpoint_js().position)
    time.sleep(0.1)
    assert len(sent.snapshot()) == n_before
    assert b.counters["ignored"] == 2
    assert any("FAULT since the last enable" in e.message for e in b.drain_events())
    rogue.unregister()
    cmd.unregister()
    ready(b)  # only an explicit enable on the bridge resumes streaming
    b.servo_jp(b.setpoint_js().position)
    assert len(sent.wait_count(n_before + 1)) == n_before + 1


def test_error_and_warning_topics_become_events(psm, bridge, arm_ns, ros_node, wait_until) -> None:
    from app.backend.crtk.msgconv import message_class

    psm()
    b = bridge()
    b.drain_events()
    for level in ("error", "warning"):
        pub = ros_node.Publisher(
            f"/{arm_ns}/{level}", message_class("std_msgs/String"), queue_size=1, latch=True
        )
        pub.publish(data=f"PSM1: a test {level}")
    events: list = []
    assert wait_until(
        lambda: (
            len([e for e in (events.extend(b.drain_events()) or events) if "a test" in e.message])
            == 2
        )
    )
    assert {(e.level, e.message) for e in events if "a test" in e.message} == {
        ("error", "PSM1: a test error"),
        ("warning", "PSM1: a test warning"),
    }


def test_move_jp_waits_for_the_goal(psm, bridge, wait_until) -> None:
    psm()
    b = ready(bridge())
    handle = b.move_jp(np.array([0.4, 0.2, -0.3]))
    assert handle.wait(5.0)
    assert not handle.is_busy()
    assert wait_until(lambda: np.allclose(b.setpoint_js().position, [0.4, 0.2, -0.3], atol=1e-9))


class FakePsm:
    """A hand-driven PSM: latched ready state; joint states at 100 Hz until paused."""

    def __init__(self, rospy, ns: str, measured, setpoint=None) -> None:
        import threading

        from app.backend.crtk.msgconv import message_class

        js, state = (
            message_class("sensor_msgs/JointState"),
            message_class("crtk_msgs/OperatingState"),
        )
        self.rospy, self.names = rospy, list(SNAKE.names())
        self.measured = np.asarray(measured, float)
        self.setpoint = self.measured if setpoint is None else np.asarray(setpoint, float)
        self.m = rospy.Publisher(f"/{ns}/measured_js", js, queue_size=10)
        self.s = rospy.Publisher(f"/{ns}/setpoint_js", js, queue_size=10)
        self.state = rospy.Publisher(f"/{ns}/operating_state", state, queue_size=1, latch=True)
        self.state.publish(state=ArmState.ENABLED.value, is_homed=True, is_busy=False)
        self.cmd = rospy.Subscriber(
            f"/{ns}/state_command", message_class("crtk_msgs/StringStamped"), lambda m: None
        )
        self.servo = rospy.Subscriber(f"/{ns}/servo_jp", js, lambda m: None)
        self.running, self.stop = threading.Event(), threading.Event()
        self.running.set()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop.wait(0.01):
            if self.running.is_set():
                stamp = self.rospy.Time.now()
                for pub, q in ((self.m, self.measured), (self.s, self.setpoint)):
                    msg = pub.data_class(name=self.names, position=list(q))
                    msg.header.stamp = stamp
                    pub.publish(msg)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        for h in (self.m, self.s, self.state, self.cmd, self.servo):
            h.unregister()


def test_stale_feedback_holds_and_reports(ros_node, arm_ns, bridge, wire, wait_until) -> None:
    fake = FakePsm(ros_node, arm_ns, SNAKE.home)
    try:
        b = bridge()
        hold, sent = wire(f"/{arm_ns}/hold", "std_msgs/Empty"), wire(f"/{arm_ns}/servo_jp")
        hold.wait_connected(b._pub["hold"])
        sent.wait_connected(b._pub["servo_jp"])

        def send_until(n: int) -> int:
            # a loaded machine may stall us past the 50 ms between the check and the send:
            # that command is held (correctly); try again until one goes out
            def one() -> bool:
                if len(sent.snapshot()) < n:
                    b.servo_jp(b.setpoint_js().position)
                    time.sleep(0.02)
                return len(sent.snapshot()) >= n

            assert wait_until(one)
            time.sleep(0.1)  # let anything in flight arrive
            return len(sent.snapshot())

        n0 = send_until(1)
        held0, holds0 = b.counters["held"], len(hold.snapshot())
        b.drain_events()
        fake.running.clear()
        time.sleep(0.1)  # feedback stops: older than the 50 ms default
        for _ in range(3):
            b.servo_jp(b.setpoint_js().position)
        time.sleep(0.1)
        assert len(sent.snapshot()) == n0  # nothing sent on stale feedback
        assert len(hold.snapshot()) == holds0 + 1  # hold published once per episode
        assert b.counters["held"] == held0 + 3
        assert any("stale feedback" in e.message for e in b.drain_events())
        fake.running.set()  # fresh again: streaming resumes
        send_until(n0 + 1)
        assert any("streaming resumed" in e.message for e in b.drain_events())
    finally:
        fake.close()


def test_tracking_error_above_the_margin_holds(ros_node, arm_ns, bridge, wire, wait_until) -> None:
    measured = SNAKE.home.copy()
    setpoint = measured.copy()
    setpoint[5] += 0.6 * SNAKE.tolerance[5]  # the arm lags its setpoint by 60 % of the tolerance
    fake = FakePsm(ros_node, arm_ns, measured, setpoint)
    try:
        b = bridge(safety=SafetyConfig(feedback_timeout_s=1.0))
        sent = wire(f"/{arm_ns}/servo_jp")
        sent.wait_connected()
        b.servo_jp(b.setpoint_js().position)
        time.sleep(0.1)
        assert sent.snapshot() == []
        assert any("tracking error on ['wrist_yaw1']" in e.message for e in b.drain_events())
    finally:
        fake.close()
