"""The simulated PSM obeys the dVRK's commands: moves along trajectories, relative and Cartesian
commands, the jaw, effort commands, unhome and the trajectory ratio."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.backend.crtk.simulated.psm_messages import quaternion
from app.backend.crtk.simulated.trajectory import psm_limits
from tests.support.dvrk_client import DvrkClient

pytestmark = pytest.mark.ros

V_MAX, A_MAX = psm_limits(8)


@pytest.fixture
def ready_client(psm, ros_node, arm_ns, wait_until):
    """A connected, enabled and homed client of a fresh simulated PSM (kinematic arm)."""
    node = psm()
    c = DvrkClient(ros_node, arm_ns)
    assert c.wait_connected() == []
    c.ready(wait_until)
    yield node, c
    c.close()


def _pose(c: DvrkClient, topic: str = "setpoint_cp") -> np.ndarray:
    p = c.last(topic)["pose"]
    return np.array([p["position"][k] for k in "xyz"])


def test_move_jp_follows_a_trajectory_within_the_dvrk_limits(ready_client, wait_until) -> None:
    node, c = ready_client
    start = c.position("setpoint_js")
    goal = start.copy()
    goal[0] += 0.3  # yaw, a virtual joint: it used to jump in one sample
    goal[2] -= 0.02  # insertion
    n0, s0 = len(c.topics["setpoint_js"].all()), len(c.topics["operating_state"].all())
    c.send("move_jp", position=goal.tolist())
    c.wait_move(wait_until, s0)
    assert wait_until(lambda: np.allclose(c.position(), goal, atol=1e-6))
    samples = c.topics["setpoint_js"].all()[n0:]
    yaw = np.array([m["position"][0] for m in samples])
    inside = yaw[(yaw > start[0] + 1e-4) & (yaw < goal[0] - 1e-4)]
    assert len(inside) >= 10  # many intermediate samples, no jump
    velocity = np.array([m["velocity"] for m in samples])
    assert np.all(np.abs(velocity) <= V_MAX + 1e-9)
    assert np.max(np.abs(velocity[:, 0])) > 0.1  # it reports the trajectory's velocity
    assert np.all(np.diff(yaw) >= -1e-12)  # monotonic: a rest-to-rest profile
    assert node.motion.ratio == 1.0


def test_set_ratio_slows_moves_and_is_published(ready_client, wait_until) -> None:
    _, c = ready_client
    c.send("trajectory_j/set_ratio", data=0.25)
    assert wait_until(lambda: c.last("trajectory_j/ratio")["data"] == 0.25)
    goal = c.position("setpoint_js")
    goal[1] += 0.2
    n0, s0 = len(c.topics["setpoint_js"].all()), len(c.topics["operating_state"].all())
    c.send("move_jp", position=goal.tolist())
    c.wait_move(wait_until, s0)
    velocity = np.array([m["velocity"][1] for m in c.topics["setpoint_js"].all()[n0:]])
    assert np.max(np.abs(velocity)) <= 0.25 * V_MAX[1] + 1e-9
    c.send("trajectory_j/set_ratio", data=1.5)  # out of ]0, 1]: refused
    assert wait_until(lambda: any("ratio must be in ]0, 1]" in t for t in c.texts("warning")))
    assert c.last("trajectory_j/ratio")["data"] == 0.25


def test_move_to_the_current_position_still_reports_busy_then_idle(
    ready_client, wait_until
) -> None:
    _, c = ready_client
    s0 = len(c.topics["operating_state"].all())
    c.send("move_jp", position=c.position("setpoint_js").tolist())
    c.wait_move(wait_until, s0)


def test_relative_commands_add_to_the_latest_setpoint(ready_client, wait_until) -> None:
    _, c = ready_client
    before = c.position("setpoint_js")
    dq = np.zeros(8)
    dq[3] = 0.01  # roll
    c.send("servo_jr", position=dq.tolist())
    assert wait_until(lambda: np.allclose(c.position("setpoint_js"), before + dq, atol=1e-9))
    s0 = len(c.topics["operating_state"].all())
    dq = np.zeros(8)
    dq[0] = -0.1
    c.send("move_jr", position=dq.tolist())
    c.wait_move(wait_until, s0)
    expected = before.copy()
    expected[3] += 0.01
    expected[0] -= 0.1
    assert wait_until(lambda: np.allclose(c.position("setpoint_js"), expected, atol=1e-6))


def test_unequal_snake_pairs_act_as_one_actuator(ready_client, wait_until) -> None:
    _, c = ready_client
    q = c.position("setpoint_js")
    q[4], q[7] = q[4] + 0.04, q[7]  # pitch1 moved alone: the PID gets the pair's sum
    c.send("servo_jp", position=q.tolist())
    mean = q[4] - 0.02
    assert wait_until(
        lambda: np.allclose(c.position("setpoint_js")[[4, 7]], [mean, mean], atol=1e-6)
    )
    assert not any("paired" in t for t in c.texts("warning"))


def test_servo_cp_and_move_cp_reach_the_pose(ready_client, wait_until) -> None:
    _, c = ready_client
    assert wait_until(lambda: c.topics["setpoint_cp"].last() is not None)
    msg = c.last("setpoint_cp")
    start = _pose(c)
    pose = c.pubs["servo_cp"].data_class()
    pose.pose.orientation.x, pose.pose.orientation.y = (
        msg["pose"]["orientation"]["x"],
        msg["pose"]["orientation"]["y"],
    )
    pose.pose.orientation.z, pose.pose.orientation.w = (
        msg["pose"]["orientation"]["z"],
        msg["pose"]["orientation"]["w"],
    )
    goal = start + [0.002, -0.001, 0.001]
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = goal
    c.pubs["servo_cp"].publish(pose)
    assert wait_until(lambda: np.allclose(_pose(c), goal, atol=1e-5)), _pose(c)
    q = c.position("setpoint_js")
    assert q[4] == pytest.approx(q[7]) and q[5] == pytest.approx(q[6])  # pairs kept equal
    goal = start + [-0.03, 0.02, 0.0]
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = goal
    s0 = len(c.topics["operating_state"].all())
    c.pubs["move_cp"].publish(pose)
    c.wait_move(wait_until, s0)
    assert wait_until(lambda: np.allclose(_pose(c, "measured_cp"), goal, atol=1e-4)), _pose(
        c, "measured_cp"
    )
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.0, 0.0, 0.0
    c.pubs["move_cp"].publish(pose)  # at the RCM: refused like the dVRK's IK
    assert wait_until(lambda: any("too close to RCM" in t for t in c.texts("warning")))


def test_the_jaw_is_its_own_joint_and_makes_the_arm_busy(ready_client, wait_until) -> None:
    _, c = ready_client
    s0 = len(c.topics["operating_state"].all())
    c.send("jaw/move_jp", position=[math.radians(30.0)])
    c.wait_move(wait_until, s0)
    assert wait_until(lambda: c.position("jaw/measured_js")[0] == pytest.approx(math.radians(30.0)))
    c.send("jaw/move_jp", position=[math.radians(80.0)])  # past the 400117's 50 deg
    assert wait_until(lambda: c.position("jaw/setpoint_js")[0] == pytest.approx(0.872665))
    c.send("jaw/servo_jp", position=[0.1])
    assert wait_until(lambda: c.position("jaw/measured_js")[0] == pytest.approx(0.1))
    c.send("jaw/servo_jf", effort=[0.05])
    assert wait_until(lambda: c.last("jaw/measured_js")["effort"] == [0.05])
    c.send("jaw/servo_jp", position=[0.1, 0.2])
    assert wait_until(lambda: "PSM1: jaw/servo_jp, expected 1 joints, got 2" in c.texts("warning"))


def test_effort_commands_are_reported_and_map_through_the_jacobian(
    ready_client, wait_until
) -> None:
    _, c = ready_client

    def newest_setpoint() -> np.ndarray:
        """A setpoint_js published after this call (not one still in flight from before)."""
        n = len(c.topics["setpoint_js"].all())
        assert wait_until(lambda: len(c.topics["setpoint_js"].all()) > n + 1)
        return np.asarray(c.position("setpoint_js"))

    assert wait_until(lambda: not c.state()["is_busy"])  # earlier moves are over
    held = newest_setpoint()
    c.send("servo_jf", effort=[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert wait_until(lambda: c.last("measured_js")["effort"][2] == 1.0)
    assert np.allclose(newest_setpoint(), held)  # no dynamics: the position holds
    wrench = c.pubs["spatial/servo_cf"].data_class()
    wrench.wrench.force.x, wrench.wrench.torque.z = 0.5, 0.01
    c.pubs["spatial/servo_cf"].publish(wrench)

    def reported() -> bool:
        w = c.last("spatial/measured_cf")["wrench"]
        return np.allclose(
            [w["force"]["x"], w["force"]["y"], w["torque"]["z"]], [0.5, 0.0, 0.01], atol=1e-6
        )

    assert wait_until(reported)
    c.send("free")
    assert wait_until(lambda: not any(c.last("measured_js")["effort"]))
    c.send("hold")


def test_unhome_then_commands_are_ignored_until_home(ready_client, wait_until) -> None:
    node, c = ready_client
    c.send("state_command", string="unhome")
    assert wait_until(lambda: not c.state()["is_homed"] and c.state()["state"] == "ENABLED")
    c.send("servo_jr", position=[0.0] * 8)
    assert wait_until(lambda: "PSM1: servo_jr, arm not ready" in c.texts("warning"))
    assert not any("invalid command" in t for t in c.texts("warning"))
    c.send("state_command", string="home")
    assert wait_until(lambda: c.state()["is_homed"] and not c.state()["is_busy"])


def test_settings_topics_are_accepted(ready_client, wait_until) -> None:
    node, c = ready_client
    c.send("emulate_tool_present", data=True)
    c.send("use_gravity_compensation", data=True)
    c.send("body/set_cf_orientation_absolute", data=True)
    assert wait_until(lambda: all(node.settings.values()))
    assert quaternion(np.eye(3)) == (0.0, 0.0, 0.0, 1.0)
