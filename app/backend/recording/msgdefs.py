"""ROS 2 message definitions and topic names of ``session.mcap`` (the contract with other tools).

Standard types (``sensor_msgs/msg/JointState``, ``sensor_msgs/msg/CompressedImage``) are
used where one fits, so that Foxglove, Rerun and PlotJuggler plot them without help; the
controller's own messages are ``ddpmi_msgs/msg/*``, whose definitions travel inside the
file (MCAP schema records), so every ROS 2 aware tool decodes them too.

Every per-step message has ``sequence = step`` in its MCAP record; the ``ddpmi_msgs``
messages also carry ``step`` and the monotonic session time ``t_s`` (s) in the body.

``/<arm>/*`` (e.g. ``/PSM1/measured_js``) hold the arm's joints as the arm publishes them
(a PSM: all its joints, the dVRK's names); the controller's ``n`` inputs are on
``/ddpmi/measured_js``, ``/ddpmi/setpoint_js`` and ``/ddpmi/servo_jp`` (:data:`INPUT_TOPICS`).
Recordings of format 1 had the inputs on the arm topics (:func:`input_topics` reads both).
"""

from __future__ import annotations

from collections.abc import Container
from typing import NamedTuple

_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"


def _with_header(body: str) -> str:
    """Append the Header and Time dependencies, as the ROS 2 ``.msg`` concatenation wants."""
    return (
        f"{body}\n{_SEP}\nMSG: std_msgs/Header\n{_HEADER}"
        f"{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}"
    )


class MsgType(NamedTuple):
    """A ROS 2 type: its name (``pkg/msg/Name``) and its full definition text."""

    name: str
    definition: str


JOINT_STATE = MsgType(
    "sensor_msgs/msg/JointState",
    _with_header(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort"
    ),
)

COMPRESSED_IMAGE = MsgType(
    "sensor_msgs/msg/CompressedImage",
    _with_header("std_msgs/Header header\nstring format\nuint8[] data"),
)

FEATURES = MsgType(
    "ddpmi_msgs/msg/Features",
    _with_header(
        "# Tracked feature points of one control step; header.stamp = capture time of the frame.\n"
        "std_msgs/Header header\n"
        "uint64 step\n"
        "float64 t_s          # session time, s (monotonic)\n"
        "string[] name        # marker names\n"
        "float64[] u          # px, NaN where invalid\n"
        "float64[] v          # px, NaN where invalid\n"
        "bool[] valid\n"
        "float64[] true_u     # simulation ground truth, px (empty when unknown)\n"
        "float64[] true_v\n"
        "float64[] gamma      # feedback feature vector as the controller used it\n"
        "int64 frame_index    # camera frame counter, -1 without a frame\n"
        "float64 frame_stamp_s  # frame capture time on the camera clock, s (NaN without)"
    ),
)

TARGET = MsgType(
    "ddpmi_msgs/msg/Target",
    _with_header(
        "std_msgs/Header header\nuint64 step\nfloat64 t_s\n"
        "string goal_kind     # target, curvature, radius, none\n"
        "float64[] gamma_d    # goal feature vector (NaN when no goal)"
    ),
)

ERROR = MsgType(
    "ddpmi_msgs/msg/ControlError",
    _with_header(
        "std_msgs/Header header\nuint64 step\nfloat64 t_s\n"
        "float64[] error      # e = gamma - gamma_d\n"
        "float64 ede          # |e|, px (NaN without a goal)\n"
        "float64 ymm          # Yoshikawa manipulability sqrt(det(J J^T))"
    ),
)

JACOBIAN = MsgType(
    "ddpmi_msgs/msg/JacobianStep",
    _with_header(
        "# The estimate J (row-major rows x cols) and the step it produced this control step.\n"
        "std_msgs/Header header\nuint64 step\nfloat64 t_s\n"
        "uint32 rows\nuint32 cols\nfloat64[] data\n"
        "bool updated         # Broyden update applied this step\n"
        "float64[] dtheta     # increment sent this step (zeros when holding)\n"
        "string controller_status"
    ),
)

PHASE = MsgType(
    "ddpmi_msgs/msg/Phase",
    _with_header(
        "std_msgs/Header header\nuint64 step\nfloat64 t_s\n"
        "string phase         # idle, learning, converging, contact, converged\n"
        "string state         # engine state (RUNNING, PAUSED ...)\n"
        "string mode          # autonomy, teleop, idle\n"
        "float64 loop_hz\n"
        "int8 contact_true    # simulator contact flag: 1, 0, or -1 when unknown\n"
        "float64 arm_stamp_s  # stamp of the arm's measured_js on the arm's own clock, s"
    ),
)

EVENT = MsgType(
    "ddpmi_msgs/msg/Event",
    _with_header(
        "std_msgs/Header header\nuint64 step\nfloat64 t_s\n"
        "string kind\nstring level\nstring message\n"
        "string data_json     # the event's data as JSON"
    ),
)

CAMERA_TOPIC = "/camera/image/compressed"
FEATURES_TOPIC = "/ddpmi/features"
TARGET_TOPIC = "/ddpmi/target"
ERROR_TOPIC = "/ddpmi/error"
JACOBIAN_TOPIC = "/ddpmi/jacobian"
PHASE_TOPIC = "/ddpmi/phase"
EVENTS_TOPIC = "/ddpmi/events"


class ArmTopics(NamedTuple):
    """Three CRTK-style joint topics: the arm's own, or the controller's inputs."""

    measured_js: str
    """Measured joints (inputs: θ)."""
    setpoint_js: str
    """Setpoint (inputs: θ_ref, the setpoint the command was built on)."""
    servo_jp: str
    """Absolute command sent (inputs: θ_ref + Δθ, every step; arm: when one went out)."""


#: The controller's inputs θ, θ_ref, θ_cmd (``sensor_msgs/msg/JointState``, input names).
INPUT_TOPICS = ArmTopics("/ddpmi/measured_js", "/ddpmi/setpoint_js", "/ddpmi/servo_jp")


def arm_topics(namespace: str) -> ArmTopics:
    """``/<namespace>/measured_js`` etc., e.g. ``/PSM1/servo_jp``."""
    return ArmTopics(
        f"/{namespace}/measured_js", f"/{namespace}/setpoint_js", f"/{namespace}/servo_jp"
    )


def input_topics(topics: Container[str], namespace: str) -> ArmTopics:
    """Where a recording holds the controller's inputs: :data:`INPUT_TOPICS`, or the arm
    topics in a format-1 recording (no ``/ddpmi/measured_js`` among ``topics``)."""
    return INPUT_TOPICS if INPUT_TOPICS.measured_js in topics else arm_topics(namespace)


def all_topics(namespace: str) -> tuple[str, ...]:
    """Every topic a session writes, arm topics first."""
    return (
        *arm_topics(namespace),
        *INPUT_TOPICS,
        CAMERA_TOPIC,
        FEATURES_TOPIC,
        TARGET_TOPIC,
        ERROR_TOPIC,
        JACOBIAN_TOPIC,
        PHASE_TOPIC,
        EVENTS_TOPIC,
    )
