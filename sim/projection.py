"""Ground-truth pinhole projection of the scene camera (test and benchmark oracle only).

MuJoCo's camera looks along its local ``-z`` with ``+y`` up. With ``R_wc`` the camera axes
in world (``cam_xmat``) and ``c`` its position, the OpenCV camera frame (x right, y down,
z forward) is ``R = diag(1, -1, -1) R_wc^T``, ``t = -R c``, and a world point ``p`` maps to

.. math::
    u = f \\frac{X}{Z} + \\frac{W}{2}, \\qquad v = f \\frac{Y}{Z} + \\frac{H}{2},
    \\qquad f = \\frac{H/2}{\\tan(\\mathrm{fovy}/2)},\\quad (X, Y, Z) = R p + t

with the pixel origin at the top-left corner of the image (pixel ``i`` covers ``[i, i+1)``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

_FLIP = np.diag([1.0, -1.0, -1.0])


class PinholeCamera(NamedTuple):
    """Intrinsics and extrinsics of the scene camera at one instant."""

    K: np.ndarray
    """``(3, 3)`` intrinsic matrix, px."""
    R: np.ndarray
    """``(3, 3)`` world -> OpenCV camera rotation."""
    t: np.ndarray
    """``(3,)`` world -> camera translation, m."""
    width: int
    """Image width, px."""
    height: int
    """Image height, px."""

    def project(self, points_w: np.ndarray) -> np.ndarray:
        """Pixels ``(M, 2)`` of world points ``(M, 3)``; rows behind the camera are NaN."""
        pc = points_w @ self.R.T + self.t
        z = pc[:, 2:3]
        uv = (pc[:, :2] / np.where(z > 1e-9, z, np.nan)) * self.K[0, 0] + self.K[:2, 2]
        return uv

    def depth(self, points_w: np.ndarray) -> np.ndarray:
        """Depth along the optical axis of world points ``(M, 3)``, m."""
        return (points_w @ self.R.T + self.t)[:, 2]


def pinhole(
    model: mujoco.MjModel, data: mujoco.MjData, cam_id: int, width: int, height: int
) -> PinholeCamera:
    """The camera ``cam_id`` as a :class:`PinholeCamera` for a ``width`` x ``height`` image.

    Requires ``mj_forward``/``mj_step`` to have run (``cam_xpos``/``cam_xmat`` are read).
    """
    f = 0.5 * height / math.tan(math.radians(model.cam_fovy[cam_id]) / 2)
    K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    R_wc = data.cam_xmat[cam_id].reshape(3, 3)
    R = _FLIP @ R_wc.T
    t = -R @ data.cam_xpos[cam_id]
    return PinholeCamera(K=K, R=R, t=t, width=width, height=height)
