"""Configuration of the CRTK bridge (frozen, tyro-friendly: every field documents itself)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from app.backend.crtk.transport import Transport


@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """The bridge's own safety layer (on top of the joint map's limits and step caps)."""

    feedback_timeout_s: float = 0.05
    """``measured_js``/``setpoint_js`` older than this (s) -> hold instead of commanding."""
    tracking_fraction: float = 0.5
    """Hold when |setpoint - measured| exceeds this fraction of a joint's PID tolerance."""
    echo_window_s: float = 0.1
    """A command sent less than this long ago (s) also bounds the next step (its echo may lag)."""
    send_hold: bool = True
    """Publish ``hold`` once when the bridge starts holding (stale feedback, tracking error)."""

    def __post_init__(self) -> None:
        if not self.feedback_timeout_s > 0:
            raise ValueError(f"feedback_timeout_s must be > 0, got {self.feedback_timeout_s}")
        if not 0 < self.tracking_fraction <= 1:
            raise ValueError(f"tracking_fraction must be in (0, 1], got {self.tracking_fraction}")
        if self.echo_window_s < 0:
            raise ValueError(f"echo_window_s must be >= 0, got {self.echo_window_s}")


@dataclasses.dataclass(frozen=True)
class CrtkConnection:
    """Which arm, and how to reach it: the fields every CRTK client shares."""

    arm: str = "PSM1"
    """Arm namespace: ``PSM1``, ``PSM2`` ... (topics ``/PSM1/measured_js`` ...); may be nested."""
    transport: Literal["ros1", "rosbridge"] = "ros1"
    """``ros1``: rospy on a ROS 1 master; ``rosbridge``: roslibpy to a rosbridge server."""
    ros_master_uri: str | None = None
    """ROS 1 master (``ros1``); None uses ``$ROS_MASTER_URI`` or http://127.0.0.1:11311."""
    rosbridge_url: str = "ws://127.0.0.1:9090"
    """rosbridge server (``rosbridge``)."""
    ros_version: Literal[1, 2] = 1
    """ROS version of the robot side of rosbridge (dVRK 2.4 recommends ROS 2)."""

    @property
    def namespace(self) -> str:
        """``/PSM1`` form of :attr:`arm` (leading slash, no trailing one)."""
        return "/" + self.arm.strip("/")

    def topic(self, name: str) -> str:
        """Full topic name, e.g. ``topic("measured_js") == "/PSM1/measured_js"``."""
        return f"{self.namespace}/{name}"

    def open_transport(self, connect_timeout_s: float = 5.0) -> Transport:
        """Connect (rospy or roslibpy, imported only now).

        Raises:
            RosUnavailable: the middleware is missing or the master/server does not answer.
        """
        from app.backend.crtk.transport import make_transport

        return make_transport(
            self.transport,
            ros_master_uri=self.ros_master_uri,
            rosbridge_url=self.rosbridge_url,
            ros_version=self.ros_version,
            connect_timeout_s=connect_timeout_s,
        )

    def __post_init__(self) -> None:
        if not self.arm.strip("/"):
            raise ValueError("arm namespace must not be empty (e.g. PSM1)")


@dataclasses.dataclass(frozen=True)
class CrtkConfig(CrtkConnection):
    """Where the PSM is, how to reach it, and how its joints map to the controller's inputs."""

    joint_map: str = "snake5mm"
    """Built-in joint map (snake5mm, needle_driver8mm, cm3_discs) or a path to a TOML file."""
    joint_names: Literal["auto", "plain", "outer"] = "auto"
    """dVRK joint naming: ``plain`` (2.3+), ``outer`` (``outer_*``, 2.0-2.2), or detect."""
    operating_state_type: str = "crtk_msgs/OperatingState"
    """Type of ``operating_state``; ``crtk_msgs/operating_state`` before crtk_msgs 1.1.0."""
    connect_timeout_s: float = 5.0
    """Wait this long (s) for the first ``measured_js``, ``setpoint_js`` and ``operating_state``."""
    enable_timeout_s: float = 5.0
    """Wait this long (s) for ENABLED after ``enable`` or DISABLED after ``disable``."""
    home_timeout_s: float = 60.0
    """Wait this long (s) for ``is_homed`` after ``home``."""
    safety: SafetyConfig = dataclasses.field(default_factory=SafetyConfig)
    """The bridge's safety layer."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for field in ("connect_timeout_s", "enable_timeout_s", "home_timeout_s"):
            if not getattr(self, field) > 0:
                raise ValueError(f"{field} must be > 0, got {getattr(self, field)}")
