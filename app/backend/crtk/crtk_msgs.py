"""``crtk_msgs`` message classes for rospy, generated at run time when the package is absent.

The dVRK's ``operating_state`` (``crtk_msgs/OperatingState``, named ``crtk_msgs/operating_state``
before crtk_msgs 1.1.0) and ``state_command`` (``crtk_msgs/StringStamped``) are not in Debian.
ROS 1 matches publishers and subscribers by type name *and* MD5 of the definition, so the
classes are generated with ``genpy.dynamic`` from the exact field lists of crtk_msgs 1.3.0 and
their MD5s checked against the real ones before they are used. They are registered as
``sys.modules["crtk_msgs"]`` / ``["crtk_msgs.msg"]`` so that ``import crtk_msgs.msg`` and type
strings such as ``"crtk_msgs/OperatingState"`` resolve in this process (rosbridge server too).
"""

from __future__ import annotations

import sys
import threading
import types

from app.backend.crtk._rospy import import_rospy

#: Field lists of crtk_msgs 1.3.0 (comments dropped; they do not enter the MD5).
DEFINITIONS: dict[str, str] = {
    "OperatingState": "std_msgs/Header header\nstring state\nbool is_homed\nbool is_busy\n",
    "operating_state": "std_msgs/Header header\nstring state\nbool is_homed\nbool is_busy\n",
    "StringStamped": "std_msgs/Header header\nstring string\n",
}

#: MD5 sums of the real ROS 1 messages (``rosmsg md5``), checked after generation.
MD5: dict[str, str] = {
    "OperatingState": "b1bd4021639d9d9c5fbfff78d6ff3158",
    "operating_state": "b1bd4021639d9d9c5fbfff78d6ff3158",
    "StringStamped": "5e3e46086181199270f1ac3a28a5977f",
}

_LOCK = threading.Lock()


def _installed() -> types.ModuleType | None:
    """The real (or previously generated) ``crtk_msgs.msg`` module, when it has our types."""
    try:
        from crtk_msgs import msg
    except ImportError:
        return None
    if all(hasattr(msg, name) for name in ("OperatingState", "StringStamped")):
        return msg
    return None


def ensure_crtk_msgs() -> types.ModuleType:
    """Return ``crtk_msgs.msg``, generating and registering it if no workspace provides it.

    Raises:
        RuntimeError: if a generated class's MD5 differs from the real message's (the
            definitions above would then be out of date and nothing would connect).
    """
    import_rospy()
    with _LOCK:
        found = _installed()
        if found is not None:
            return found
        import genpy.dynamic
        import std_msgs.msg

        header = "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" + std_msgs.msg.Header._full_text
        package = types.ModuleType("crtk_msgs")
        module = types.ModuleType("crtk_msgs.msg")
        package.msg = module  # type: ignore[attr-defined]
        package.__path__ = []  # a package, so that ``import crtk_msgs.msg`` works
        for name, fields in DEFINITIONS.items():
            full = f"crtk_msgs/{name}"
            cls = genpy.dynamic.generate_dynamic(full, fields + header)[full]
            if cls._md5sum != MD5[name]:
                raise RuntimeError(
                    f"generated {full} has MD5 {cls._md5sum}, the real message {MD5[name]}"
                )
            setattr(module, name, cls)
        sys.modules["crtk_msgs"] = package
        sys.modules["crtk_msgs.msg"] = module
        return module
