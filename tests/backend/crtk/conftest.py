"""Fixtures for tests against a real ROS 1 master on loopback (started here, never by hand).

* ``ros_master`` (session): the process's in-process ``rosmaster`` on a free port
  (:func:`app.backend.crtk.simulated.master.process_master`), with ``ROS_MASTER_URI``, ``ROS_IP``,
  ``ROS_HOSTNAME`` = 127.0.0.1 and a temporary ``ROS_HOME`` exported.
* ``ros_node`` (session): this process's rospy node on it (rospy allows one per process).
* ``arm_ns``: a fresh arm namespace per test (``t7/PSM1``) so latched topics never leak.
* ``psm``: starts a simulated PSM node (kinematic arm) in ``arm_ns``.
* ``rosbridge`` (session): a rosbridge v2 server on a free port, forwarding to the master.
* ``wire``: records what is actually published on a topic.

Other test folders can reuse the same master by calling ``process_master()`` in their own
fixture. Tests using these fixtures are marked ``ros``; they skip only when Debian's ROS
packages are missing (``sudo scripts/setup-system.sh ros``).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from app.backend.crtk._rospy import RosUnavailable, ensure_node, import_rospy
from app.backend.crtk.simulated.master import LocalMaster, process_master

_COUNTER = itertools.count(1)
_HERE = __file__.rsplit("/", 1)[0]


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    # Debian's rospy 1.15 still calls Condition.notifyAll() (from its own threads)
    for item in items:
        if str(item.fspath).startswith(_HERE):
            item.add_marker(pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning"))


def _ros_missing() -> str | None:
    try:
        import_rospy()
        import rosmaster.master  # noqa: F401
    except (RosUnavailable, ImportError) as exc:
        return f"ROS 1 not installed ({exc}); run `sudo scripts/setup-system.sh ros`"
    return None


@pytest.fixture(scope="session")
def ros_master() -> LocalMaster:
    missing = _ros_missing()
    if missing:
        pytest.skip(missing)
    return process_master()


@pytest.fixture(scope="session")
def ros_node(ros_master: LocalMaster) -> Any:
    return ensure_node("pytest", ros_master.uri)


@pytest.fixture
def arm_ns() -> str:
    return f"t{next(_COUNTER)}/PSM1"


@pytest.fixture
def psm(ros_node: Any, arm_ns: str) -> Iterator[Callable[..., Any]]:
    """``psm(joint_map="snake5mm", joint_names="plain", **kinematic)`` -> the running PsmNode."""
    from app.backend.crtk.jointmap import load_joint_map
    from app.backend.crtk.simulated.kinematic_arm import KinematicArm, KinematicArmConfig
    from app.backend.crtk.simulated.psm_node import PsmNode, PsmNodeConfig

    nodes: list[Any] = []

    def make(
        joint_map: str = "snake5mm",
        joint_names: str = "plain",
        ns: str | None = None,
        **kinematic: float,
    ):
        jm = load_joint_map(joint_map)
        arm = KinematicArm(KinematicArmConfig.from_joint_map(jm, **kinematic))
        node = PsmNode(arm, PsmNodeConfig(arm=ns or arm_ns, joint_names=joint_names), joint_map=jm)  # type: ignore[arg-type]
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.close()


@pytest.fixture(scope="session")
def rosbridge(ros_node: Any) -> Iterator[Any]:
    from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer

    server = RosbridgeServer(port=0).start()
    yield server
    server.close()


class Wire:
    """Every message published on one topic, as received by an independent rospy subscriber."""

    def __init__(self, rospy: Any, topic: str, type_name: str) -> None:
        from app.backend.crtk.msgconv import message_class, to_dict

        self.messages: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._to_dict = to_dict
        self._sub = rospy.Subscriber(topic, message_class(type_name), self._on, queue_size=None)

    def _on(self, msg: Any) -> None:
        with self._lock:
            self.messages.append(self._to_dict(msg))

    def snapshot(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self.messages)

    def wait_count(self, n: int, timeout_s: float = 3.0) -> list[dict[str, Any]]:
        deadline = time.monotonic() + timeout_s
        while len(self.snapshot()) < n and time.monotonic() < deadline:
            time.sleep(0.005)
        return self.snapshot()

    def wait_connected(
        self, publisher: Any = None, subscribers: int = 1, timeout_s: float = 3.0
    ) -> None:
        """Wait until a publisher is connected to the wire (messages sent before are lost).

        ROS 1 registers a connection on the two ends at slightly different moments; with
        ``publisher`` (anything with ``num_subscribers()`` or ``get_num_connections()``) also
        wait until that end counts ``subscribers`` connections (subscribers inside one process
        share one connection per topic).
        """
        deadline = time.monotonic() + timeout_s
        while self._sub.get_num_connections() < 1:
            assert time.monotonic() < deadline, "no publisher connected to the wire"
            time.sleep(0.005)
        if publisher is not None:
            count = getattr(publisher, "num_subscribers", None) or publisher.get_num_connections
            while count() < subscribers:
                assert time.monotonic() < deadline, "the publisher does not see the wire"
                time.sleep(0.005)

    def close(self) -> None:
        self._sub.unregister()


@pytest.fixture
def wire(ros_node: Any) -> Iterator[Callable[[str, str], Wire]]:
    wires: list[Wire] = []

    def make(topic: str, type_name: str = "sensor_msgs/JointState") -> Wire:
        w = Wire(ros_node, topic, type_name)
        wires.append(w)
        return w

    yield make
    for w in wires:
        w.close()


def _wait_until(predicate: Callable[[], bool], timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


@pytest.fixture
def wait_until() -> Callable[..., bool]:
    """``wait_until(predicate, timeout_s=3.0)``: poll every 5 ms; the predicate's final value."""
    return _wait_until
