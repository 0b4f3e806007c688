"""The simulated PSM serves every topic and service of dvrk_python's ``dvrk.psm``, with dVRK content."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.crtk.msgconv import message_class
from tests.support.dvrk_client import COMMANDS, PUBLISHED, SERVICES, DvrkClient

pytestmark = pytest.mark.ros


@pytest.fixture
def client(ros_node, arm_ns):
    made: list[DvrkClient] = []

    def make() -> DvrkClient:
        made.append(DvrkClient(ros_node, arm_ns))
        return made[-1]

    yield make
    for c in made:
        c.close()


def test_every_topic_of_dvrk_psm_connects(psm, client, ros_node, arm_ns) -> None:
    psm()
    c = client()
    assert c.wait_connected() == []  # what crtk's check_connections() waits for
    import rosgraph

    master = rosgraph.Master("/pytest_probe")
    types = dict(master.getTopicTypes())
    for topic, type_name in {**PUBLISHED, **COMMANDS}.items():
        assert types[f"/{arm_ns}/{topic}"] == type_name, topic
    for name in SERVICES:
        ros_node.wait_for_service(f"/{arm_ns}/{name}", timeout=15)


def test_joint_states_carry_velocity_effort_and_the_jaw(psm, client, wait_until) -> None:
    psm()
    c = client()
    c.wait_received(wait_until)
    js = c.last("measured_js")
    assert len(js["position"]) == len(js["velocity"]) == len(js["effort"]) == 8
    jaw = c.last("jaw/measured_js")
    assert jaw["name"] == ["jaw"] and len(jaw["position"]) == 1
    assert c.last("trajectory_j/ratio")["data"] == 1.0  # latched


def test_cartesian_state_is_the_psm_and_tool_kinematics(psm, client, wait_until) -> None:
    psm()
    c = client()
    assert c.wait_connected() == []
    c.wait_received(wait_until)
    # home: yaw = pitch = 0, insertion 0.12 m, tool straight. The 400117's tooltip is on the
    # shaft axis (-z of the RCM frame): insertion - 0.4318 + 0.4024 m (shaft), 3 x 0.0034 m
    # (snake segments), 0.0171 m (tooltip offset) past the RCM. x, y: the tables' 1.5708.
    p = c.last("measured_cp")["pose"]["position"]
    depth = 0.12 - 0.4318 + 0.4024 + 3 * 0.0034 + 0.0171
    assert np.allclose([p["x"], p["y"], p["z"]], [0.0, 0.0, -depth], atol=1e-5)
    assert c.last("measured_cp")["header"]["frame_id"].endswith("PSM1_base")
    assert c.last("local/setpoint_cp")["pose"] == c.last("setpoint_cp")["pose"]
    jac = c.last("spatial/jacobian")
    assert [d["size"] for d in jac["layout"]["dim"]] == [6, 8]
    j = np.array(jac["data"]).reshape(6, 8)
    assert np.allclose(
        j[:3, 2], [0.0, 0.0, -1.0], atol=1e-4
    )  # insertion moves the tip along the shaft
    assert np.allclose(j[3:, 2], 0.0, atol=1e-12)  # and does not rotate it
    body = np.array(c.last("body/jacobian")["data"]).reshape(6, 8)
    assert np.allclose(np.linalg.norm(body[:3], axis=0), np.linalg.norm(j[:3], axis=0), atol=1e-6)


def test_kinematics_services_answer_like_the_dvrk(
    psm, ros_node, arm_ns, client, wait_until
) -> None:
    from app.backend.crtk.crtk_msgs import ensure_crtk_msgs

    ensure_crtk_msgs()
    import crtk_msgs.srv as srv

    psm()
    c = client()
    c.wait_received(wait_until, "measured_cp")
    for name in SERVICES:
        ros_node.wait_for_service(f"/{arm_ns}/{name}", timeout=15)
    fk = ros_node.ServiceProxy(f"/{arm_ns}/forward_kinematics", srv.QueryForwardKinematics)
    q = [0.2, -0.1, 0.15, 0.3, 0.1, -0.2, -0.2, 0.1]
    res = fk(jp=q, cp=message_class("geometry_msgs/Pose")())
    assert res.result
    ik = ros_node.ServiceProxy(f"/{arm_ns}/inverse_kinematics", srv.QueryInverseKinematics)
    back = ik(cp=res.cp, jp=[0.0, 0.0, 0.12, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert back.result, back.message
    again = fk(jp=back.jp, cp=message_class("geometry_msgs/Pose")())
    p, r = res.cp.position, again.cp.position
    assert np.allclose([p.x, p.y, p.z], [r.x, r.y, r.z], atol=1e-5)
    assert back.jp[4] == pytest.approx(back.jp[7]) and back.jp[5] == pytest.approx(back.jp[6])
    three = fk(jp=q[:3], cp=message_class("geometry_msgs/Pose")())  # the first joints' frame
    assert three.result
    bad = fk(jp=[0.0] * 9, cp=message_class("geometry_msgs/Pose")())
    assert not bad.result and "expected 1 to 8 joints" in bad.message
    local = ros_node.ServiceProxy(f"/{arm_ns}/local/forward_kinematics", srv.QueryForwardKinematics)
    assert local(jp=q, cp=message_class("geometry_msgs/Pose")()).cp == res.cp
