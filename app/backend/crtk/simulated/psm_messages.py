"""Conversions between numpy values and the geometry messages of the simulated PSM.

Poses are homogeneous ``(4, 4)`` matrices (m), quaternions ``(x, y, z, w)`` as in ROS; twists and
wrenches ``(6,)`` vectors, linear part first; Jacobians ``std_msgs/Float64MultiArray`` with two
dimensions (rows 6, columns ``N``), row-major, as the dVRK publishes them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix ``(3, 3)``."""
    t = float(np.trace(r))
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        w, x, y, z = (
            0.25 * s,
            (r[2, 1] - r[1, 2]) / s,
            (r[0, 2] - r[2, 0]) / s,
            (r[1, 0] - r[0, 1]) / s,
        )
    else:
        k = int(np.argmax(np.diag(r)))
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + r[k, k] - r[i, i] - r[j, j]))
        v = [0.0, 0.0, 0.0]
        v[k], v[i], v[j] = 0.25 * s, (r[i, k] + r[k, i]) / s, (r[j, k] + r[k, j]) / s
        w = (r[j, i] - r[i, j]) / s
        x, y, z = v
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix ``(3, 3)`` of a quaternion (normalised here; zero raises ValueError)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 1e-9 or not math.isfinite(n):
        raise ValueError("orientation quaternion is zero or not finite")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def fill_pose(pose: Any, t: np.ndarray) -> None:
    """Write ``t`` ``(4, 4)`` into a ``geometry_msgs/Pose``."""
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in t[:3, 3])
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion(t[:3, :3])


def read_pose(pose: Any) -> np.ndarray:
    """``(4, 4)`` from a ``geometry_msgs/Pose`` (ValueError when not finite or zero quaternion)."""
    p, o = pose.position, pose.orientation
    t = np.eye(4)
    t[:3, :3] = rotation(o.x, o.y, o.z, o.w)
    t[:3, 3] = (p.x, p.y, p.z)
    if not np.all(np.isfinite(t)):
        raise ValueError("pose is not finite")
    return t


def fill_twist(twist: Any, v: np.ndarray) -> None:
    """Write ``(6,)`` (linear m/s, angular rad/s) into a ``geometry_msgs/Twist``."""
    twist.linear.x, twist.linear.y, twist.linear.z = (float(a) for a in v[:3])
    twist.angular.x, twist.angular.y, twist.angular.z = (float(a) for a in v[3:])


def fill_wrench(wrench: Any, w: np.ndarray) -> None:
    """Write ``(6,)`` (force N, torque N m) into a ``geometry_msgs/Wrench``."""
    wrench.force.x, wrench.force.y, wrench.force.z = (float(a) for a in w[:3])
    wrench.torque.x, wrench.torque.y, wrench.torque.z = (float(a) for a in w[3:])


def read_wrench(wrench: Any) -> np.ndarray:
    """``(6,)`` from a ``geometry_msgs/Wrench`` (ValueError when not finite)."""
    f, t = wrench.force, wrench.torque
    w = np.array([f.x, f.y, f.z, t.x, t.y, t.z], dtype=float)
    if not np.all(np.isfinite(w)):
        raise ValueError("wrench is not finite")
    return w


def jacobian_message(cls: type, dim_cls: type, jac: np.ndarray) -> Any:
    """A ``std_msgs/Float64MultiArray`` holding ``jac`` ``(6, N)`` row-major."""
    rows, cols = jac.shape
    msg = cls(data=jac.reshape(-1).tolist())
    msg.layout.dim = [
        dim_cls(label="rows", size=rows, stride=rows * cols),
        dim_cls(label="columns", size=cols, stride=cols),
    ]
    return msg
