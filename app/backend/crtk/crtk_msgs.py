"""``crtk_msgs`` message classes for rospy, generated at run time when the package is absent.

The dVRK's ``operating_state`` (``crtk_msgs/OperatingState``, named ``crtk_msgs/operating_state``
before crtk_msgs 1.1.0) and ``state_command`` (``crtk_msgs/StringStamped``) are not in Debian.
ROS 1 matches publishers and subscribers by type name *and* MD5 of the definition, so the
classes are generated with ``genpy.dynamic`` from the exact field lists of crtk_msgs 1.3.0 and
their MD5s checked against the real ones before they are used. They are registered as
``sys.modules["crtk_msgs"]`` / ``["crtk_msgs.msg"]`` so that ``import crtk_msgs.msg`` and type
strings such as ``"crtk_msgs/OperatingState"`` resolve in this process (rosbridge server too).
The kinematics query services (``QueryForwardKinematics``, ``QueryInverseKinematics``) are built
the same way as ``crtk_msgs.srv``: request and response messages from their field lists, the
service MD5 checked against the real one.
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

#: Request and response field lists of crtk_msgs 1.3.0's services, and their real MD5s.
SERVICES: dict[str, tuple[str, str, str]] = {
    "QueryForwardKinematics": (
        "float64[] jp\ngeometry_msgs/Pose cp\n",
        "geometry_msgs/Pose cp\nbool result\nstring message\n",
        "787c6da7a75e9886573c4af11f1a381f",
    ),
    "QueryInverseKinematics": (
        "geometry_msgs/Pose cp\nfloat64[] jp\n",
        "float64[] jp\nbool result\nstring message\n",
        "ce8dbc3b4384e2f7567488e7e75496d8",
    ),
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


def _dependencies(text: str) -> str:
    """The ``MSG:`` sections genpy needs for the geometry types a definition uses."""
    import geometry_msgs.msg

    out = ""
    for name in ("Pose", "Point", "Quaternion"):
        if name == "Pose" and "geometry_msgs/Pose " not in text:
            return out
        cls = getattr(geometry_msgs.msg, name)
        out += "\n" + "=" * 80 + f"\nMSG: geometry_msgs/{name}\n" + cls._full_text.split("\n=")[0]
    return out


def _service_module() -> types.ModuleType:
    """``crtk_msgs.srv`` with the kinematics queries (request, response and service classes)."""
    import genpy.dynamic

    module = types.ModuleType("crtk_msgs.srv")
    for name, (request, response, md5) in SERVICES.items():
        classes = {}
        for part, fields in (("Request", request), ("Response", response)):
            full = f"crtk_msgs/{name}{part}"
            classes[part] = genpy.dynamic.generate_dynamic(full, fields + _dependencies(fields))[
                full
            ]
            setattr(module, f"{name}{part}", classes[part])
        service_md5 = _service_md5(request, response)
        if service_md5 != md5:
            raise RuntimeError(
                f"generated crtk_msgs/{name} has MD5 {service_md5}, the real one {md5}"
            )
        service = type(
            name,
            (),
            {
                "_type": f"crtk_msgs/{name}",
                "_md5sum": md5,
                "_request_class": classes["Request"],
                "_response_class": classes["Response"],
            },
        )
        for cls in classes.values():
            cls._request_class, cls._response_class = classes["Request"], classes["Response"]
        setattr(module, name, service)
    return module


def _service_md5(request: str, response: str) -> str:
    """ROS 1 service MD5: of the request's then the response's MD5 text (genmsg's rule: a
    field of message type is written as that message's MD5 and its name)."""
    import hashlib

    import geometry_msgs.msg

    pose = geometry_msgs.msg.Pose._md5sum

    def text(fields: str) -> str:
        return "\n".join(line.replace("geometry_msgs/Pose", pose) for line in fields.splitlines())

    return hashlib.md5((text(request) + text(response)).encode()).hexdigest()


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
            if "crtk_msgs.srv" not in sys.modules:
                try:
                    import crtk_msgs.srv  # noqa: F401
                except ImportError:
                    sys.modules["crtk_msgs.srv"] = _service_module()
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
        package.srv = _service_module()  # type: ignore[attr-defined]
        sys.modules["crtk_msgs"] = package
        sys.modules["crtk_msgs.msg"] = module
        sys.modules["crtk_msgs.srv"] = package.srv
        return module
