"""Lazy access to Debian's ROS 1 Python packages (rospy, genpy, message modules).

Debian installs rospy for its own ``/usr/bin/python3`` under ``/usr/lib/python3/dist-packages``.
Our venv runs another CPython 3.11 build with the same ABI, so the packages import once that
folder is on ``sys.path``. It is appended (never prepended) and only when a ROS module is
actually needed, so the venv's own numpy, yaml etc. keep precedence and nothing else in the
process sees Debian's packages unless ROS is used.

rospy allows one node per process: :func:`ensure_node` initialises it once (anonymous name,
no signal handlers, loopback-friendly) and every transport, the PSM node and the rosbridge
server of this process share it.
"""

from __future__ import annotations

import os
import sys
import threading
import types
import urllib.parse
import warnings
import xmlrpc.client

#: Where Debian's ``python3-rospy`` and the ``python3-*-msgs`` packages live.
DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"

#: Printed whenever a command needs a ROS master and none answers.
MASTER_HELP = (
    "No ROS master answers at {uri}.\n"
    "Start one in another terminal with\n"
    "    rosmaster --core -p {port}\n"
    "(or `roscore`), or point ROS_MASTER_URI / --ros-master-uri at a running master.\n"
    "Without ROS installed: sudo scripts/setup-system.sh ros"
)

_NODE_LOCK = threading.Lock()


class RosUnavailable(RuntimeError):
    """ROS 1 Python packages are missing, or no master is reachable."""


def import_rospy() -> types.ModuleType:
    """Import rospy, appending Debian's dist-packages to ``sys.path`` if needed.

    Returns:
        The ``rospy`` module.

    Raises:
        RosUnavailable: when rospy is not installed (with the command that installs it).
    """
    # Debian's rospy 1.15 calls the deprecated Condition.notifyAll() from its own threads
    warnings.filterwarnings("ignore", "notifyAll", DeprecationWarning, r"rospy(\.|$)")
    try:
        import rospy
    except ImportError:
        if DEBIAN_DIST_PACKAGES not in sys.path and os.path.isdir(DEBIAN_DIST_PACKAGES):
            sys.path.append(DEBIAN_DIST_PACKAGES)
        try:
            import rospy
        except ImportError as exc:
            raise RosUnavailable(
                "rospy is not importable. Install ROS 1 from Debian with "
                "`sudo scripts/setup-system.sh ros` (python3-rospy, python3-rosmaster, "
                f"python3-sensor-msgs ...). Cause: {exc}"
            ) from exc
    return rospy


def master_uri(explicit: str | None = None) -> str:
    """The master URI to use: ``explicit``, else ``$ROS_MASTER_URI``, else the ROS default."""
    return explicit or os.environ.get("ROS_MASTER_URI") or "http://127.0.0.1:11311"


def master_reachable(uri: str, timeout_s: float = 1.0) -> bool:
    """True when an XML-RPC ROS master answers ``getPid`` at ``uri`` within ``timeout_s``."""
    parsed = urllib.parse.urlparse(uri)
    if not parsed.hostname or not parsed.port:
        return False
    import http.client

    class _Transport(xmlrpc.client.Transport):
        def make_connection(self, host: str) -> http.client.HTTPConnection:
            conn = super().make_connection(host)
            conn.timeout = timeout_s
            return conn

    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri, transport=_Transport()).getPid("/ddpmi_probe")
    except (OSError, xmlrpc.client.Error):
        return False
    return code == 1


def require_master(uri: str | None = None) -> str:
    """Return the master URI, or raise :class:`RosUnavailable` with how to start a master."""
    resolved = master_uri(uri)
    if not master_reachable(resolved):
        port = urllib.parse.urlparse(resolved).port or 11311
        raise RosUnavailable(MASTER_HELP.format(uri=resolved, port=port))
    return resolved


def _loopback_defaults(uri: str) -> None:
    """Make the node advertise 127.0.0.1 when the master is on loopback and nothing is set."""
    host = urllib.parse.urlparse(uri).hostname or ""
    if host in ("127.0.0.1", "localhost") and not (
        os.environ.get("ROS_IP") or os.environ.get("ROS_HOSTNAME")
    ):
        os.environ["ROS_IP"] = "127.0.0.1"


def ensure_node(name: str = "ddpmi", master: str | None = None) -> types.ModuleType:
    """Initialise this process's rospy node once and return ``rospy``.

    Args:
        name: Base node name; rospy appends a unique suffix (anonymous node).
        master: Master URI; only honoured by the first call in a process (rospy binds the
            master at initialisation). A later call with a different URI raises.

    Raises:
        RosUnavailable: rospy missing, no master reachable, or the process's node already
            talks to another master.
    """
    rospy = import_rospy()
    uri = master_uri(master)
    with _NODE_LOCK:
        if rospy.core.is_initialized():
            import rosgraph

            current = rosgraph.get_master_uri()
            if master is not None and current.rstrip("/") != uri.rstrip("/"):
                raise RosUnavailable(
                    f"this process's ROS node already uses the master {current}; rospy allows "
                    f"one node (and one master) per process, so {uri} cannot be used as well"
                )
            return rospy
        require_master(uri)
        os.environ["ROS_MASTER_URI"] = uri
        _loopback_defaults(uri)
        rospy.init_node(name, anonymous=True, disable_signals=True, disable_rosout=True)
    return rospy
