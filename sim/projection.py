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


class BandCentroids:
    r"""Image centroids of the visible surface of cylindrical marker bands.

    A colour tracker measures the centroid of the band pixels, not the projection of the axis
    point: the visible half of the band sits towards the camera, which shifts the centroid
    along the projected axis by up to ``(2/π) R |cos(view, axis)|`` (docs/design/vision.md). This
    computes that centroid from samples of the band's lateral surface and of the annulus of
    the end cap facing the camera (the link, of ``core_radius``, fills the cap's centre); an
    element of area ``dA`` with normal ``n`` at ``p`` covers the image area

    .. math::
        dA_{img} = f^2\, dA\, \frac{\max(0,\ n \cdot (c - p))}{Z^3}

    (``c`` the camera centre, ``Z`` the depth). Occlusion by other bodies is not modelled.
    Against segmentation-render centroids: 0.27 px (cm3) / 0.7 px (endowrist5) mean at
    320 x 240 over random poses, where the axis projection is 1.2 / 3.3 px off.
    """

    N_PHI = 16
    """Samples around the band."""
    N_T = 2
    """Samples along the band (the lateral centroid is linear in height)."""

    def __init__(self, band_radius: float, half_height: float, core_radius: float):
        """Args:
        band_radius: Band radius ``R``, m.
        half_height: Half the band length, m.
        core_radius: Radius of the link inside the band, m.
        """
        phi = (np.arange(self.N_PHI) + 0.5) * (2 * np.pi / self.N_PHI)
        t = ((np.arange(self.N_T) + 0.5) / self.N_T * 2 - 1) * half_height
        cos, sin = np.repeat(np.cos(phi), self.N_T), np.repeat(np.sin(phi), self.N_T)
        rho = 0.5 * (core_radius + band_radius)
        side = np.stack([band_radius * cos, band_radius * sin, np.tile(t, self.N_PHI)], 1)
        cap = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.full(self.N_PHI, half_height)], 1)
        self._local = np.concatenate([side, cap])
        """``(P, 3)`` sample points in the band frame (x, y radial, z along the axis), m."""
        self._normal = np.concatenate(
            [np.stack([cos, sin, np.zeros_like(cos)], 1), np.tile([0.0, 0.0, 1.0], (self.N_PHI, 1))]
        )
        self._n_side = len(side)
        self._area = np.concatenate(
            [
                np.full(len(side), band_radius * 2 * half_height * 2 * np.pi / len(side)),
                np.full(self.N_PHI, np.pi * (band_radius**2 - core_radius**2) / self.N_PHI),
            ]
        )

    def __call__(self, cam: PinholeCamera, centers: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Centroids ``(M, 2)`` px.

        Args:
            cam: The camera.
            centers: ``(M, 3)`` band centres, m.
            frames: ``(M, 3, 3)`` band orientations (columns: band x, y, z = axis; MuJoCo's
                ``geom_xmat`` of the band cylinders).
        """
        c_cam = -cam.R.T @ cam.t
        sign = np.sign(np.einsum("mk,mk->m", frames[:, :, 2], c_cam - centers))
        local = np.broadcast_to(self._local, (len(centers), *self._local.shape)).copy()
        normal = np.broadcast_to(self._normal, local.shape).copy()
        local[:, self._n_side :, 2] *= sign[:, None]  # the cap that faces the camera
        normal[:, self._n_side :, 2] *= sign[:, None]
        frames_t = frames.transpose(0, 2, 1)
        pts = centers[:, None, :] + local @ frames_t
        facing = np.einsum("mpk,mpk->mp", normal @ frames_t, c_cam - pts)
        pc = pts @ cam.R.T + cam.t
        z = np.maximum(pc[..., 2], 1e-9)
        weight = np.maximum(facing, 0.0) * self._area / z**3
        uv = pc[..., :2] / z[..., None] * cam.K[0, 0] + cam.K[:2, 2]
        return np.einsum("mp,mpk->mk", weight, uv) / weight.sum(axis=1)[:, None]
