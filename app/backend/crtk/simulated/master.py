"""A ROS 1 master in this process, on a free loopback port (tests, benchmarks, ``--start-master``).

``rosmaster.master.Master`` is the same XML-RPC master that ``rosmaster --core`` runs; in-process
it is online in milliseconds and ``stop()`` frees its port. The environment is set so that every
node started afterwards by this process or its children (``ROS_MASTER_URI``, ``ROS_IP``,
``ROS_HOSTNAME``, a private ``ROS_HOME`` for logs) finds it on 127.0.0.1.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time

from app.backend.crtk._rospy import import_rospy, master_reachable


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free on ``host`` a moment ago."""
    with socket.socket() as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def loopback_env(uri: str, ros_home: str) -> dict[str, str]:
    """The environment variables a node needs to reach the master at ``uri`` over loopback."""
    return {
        "ROS_MASTER_URI": uri,
        "ROS_IP": "127.0.0.1",
        "ROS_HOSTNAME": "127.0.0.1",
        "ROS_HOME": ros_home,
    }


class LocalMaster:
    """An in-process ROS master; use as a context manager or call :meth:`start` / :meth:`stop`.

    Args:
        port: TCP port, or 0 for a free one.
        set_env: Export the loopback environment (:func:`loopback_env`) into ``os.environ``.
    """

    def __init__(self, port: int = 0, *, set_env: bool = True) -> None:
        self.port = port or free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.ros_home = tempfile.mkdtemp(prefix="ddpmi-ros-home-")
        self._set_env = set_env
        self._master = None

    @property
    def env(self) -> dict[str, str]:
        """Environment for nodes (this process's or subprocesses') that use this master."""
        return loopback_env(self.uri, self.ros_home)

    def start(self, timeout_s: float = 5.0) -> LocalMaster:
        """Start the master and wait until it answers (at most ``timeout_s``, s)."""
        if self._set_env:
            os.environ.update(self.env)  # before rosmaster builds its URI from the hostname
        import_rospy()
        import rosmaster.master

        self._master = rosmaster.master.Master(self.port)
        self._master.start()
        deadline = time.monotonic() + timeout_s
        while not master_reachable(self.uri):
            if time.monotonic() > deadline:
                raise RuntimeError(f"in-process ROS master on {self.uri} did not come up")
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        """Stop the master and free its port; idempotent."""
        if self._master is not None:
            self._master.stop()
            self._master = None

    def __enter__(self) -> LocalMaster:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


_PROCESS_MASTER: list[LocalMaster] = []


def process_master() -> LocalMaster:
    """One in-process master for the whole process (rospy binds one master per process).

    Test suites share it: every fixture that needs ROS asks for this one instead of starting
    its own, so that tests in different folders can run in one pytest process.
    """
    if not _PROCESS_MASTER:
        _PROCESS_MASTER.append(LocalMaster().start())
    return _PROCESS_MASTER[0]
