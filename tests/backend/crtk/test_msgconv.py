"""Message dicts <-> rospy messages, and crtk_msgs generated at run time with the real MD5s."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def conv(ros_master):
    from app.backend.crtk import msgconv

    return msgconv


def test_crtk_msgs_are_generated_with_the_real_md5(conv) -> None:
    from app.backend.crtk.crtk_msgs import MD5, ensure_crtk_msgs

    msg = ensure_crtk_msgs()
    import crtk_msgs.msg

    assert crtk_msgs.msg is msg
    assert {name: getattr(msg, name)._md5sum for name in MD5} == MD5
    assert conv.message_class("crtk_msgs/msg/OperatingState") is msg.OperatingState


def test_joint_state_round_trip(conv) -> None:
    cls = conv.message_class("sensor_msgs/JointState")
    d = {
        "header": {"seq": 0, "stamp": {"secs": 12, "nsecs": 500}, "frame_id": "f"},
        "name": ["a"],
        "position": [1.5],
        "velocity": [],
        "effort": [],
    }
    msg = conv.from_dict(cls, d)
    assert msg.header.stamp.secs == 12 and msg.position == [1.5]
    assert conv.to_dict(msg) == d
    ros2 = conv.from_dict(cls, {"header": {"stamp": {"sec": 3, "nanosec": 250000000}}})
    assert ros2.header.stamp.to_sec() == pytest.approx(3.25)


def test_bytes_and_nested_arrays(conv) -> None:
    img = conv.from_dict(
        conv.message_class("sensor_msgs/CompressedImage"), {"format": "jpeg", "data": "AQI="}
    )
    assert img.data == b"\x01\x02" and conv.to_dict(img)["data"] == b"\x01\x02"
    poly = conv.from_dict(
        conv.message_class("geometry_msgs/PolygonStamped"),
        {"polygon": {"points": [{"x": 1.0, "y": 2.0, "z": 1.0}]}},
    )
    assert poly.polygon.points[0].y == 2.0
    assert conv.to_dict(poly)["polygon"]["points"] == [{"x": 1.0, "y": 2.0, "z": 1.0}]


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"nmae": []}, "has no field 'nmae'"),
        ({"position": 3.0}, "expected a list"),
        ({"name": [1]}, "expected a string"),
        ({"header": {"seq": 1.5}}, "expected an integer"),
    ],
)
def test_bad_fields_are_named(conv, data, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        conv.from_dict(conv.message_class("sensor_msgs/JointState"), data)


def test_unknown_types_and_malformed_names(conv) -> None:
    with pytest.raises(ValueError, match="unknown message type"):
        conv.message_class("nope_msgs/Nothing")
    with pytest.raises(ValueError, match="not of the form"):
        conv.normalise_type("JointState")
