r"""Where the camera image sits in the viser scene, and click ray -> image pixel.

The live image is a textured plane in the 3D scene (viser's ``scene.add_image``). Its
local frame behaves like an OpenCV camera frame: the plane is ``z = 0``, ``x`` runs right
over ``±w/2`` and ``y`` down over ``±h/2`` (``w``, ``h`` = render size, m), and it is seen
from ``-z``. A click arrives as the ray the browser cast (origin ``o``, direction ``d`` in
world coordinates), which makes the mapping independent of the viewer's camera state
(that state lags the browser while the orbit controls are damping a motion).

With the plane pose ``(R, t)`` (local -> world), the ray in the plane's frame is
:math:`o' = R^\top(o - t)`, :math:`d' = R^\top d`; it meets ``z = 0`` at
:math:`s = -o'_z / d'_z` (``s > 0``: in front of the viewer), and the hit point
:math:`(x, y)` maps to the pixel

.. math::

    u = (x / w + 1/2)\,W, \qquad v = (y / h + 1/2)\,H

for a ``W x H`` image (pixel ``i`` covers ``[i, i + 1)``; ``(0, 0)`` is the top-left corner).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import viser.transforms as vtf

#: Image plane orientation: local x -> world +x, local y (down) -> world -z, local z -> world +y.
#: The world stays z-up (viser's default) and the plane faces a viewer on the world -y side.
PLANE_WXYZ = (math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class ImagePlane:
    """Pose and size of the camera image in the scene."""

    resolution: tuple[int, int]
    """Image ``(W, H)``, px."""
    render_width: float = 0.32
    """Width of the plane in the scene, m (its height follows the image aspect)."""
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of the plane, world m."""
    wxyz: tuple[float, float, float, float] = PLANE_WXYZ
    """Orientation local -> world, quaternion (w, x, y, z)."""

    @property
    def render_height(self) -> float:
        """Height of the plane in the scene, m."""
        width, height = self.resolution
        return self.render_width * height / width

    @property
    def render_size(self) -> tuple[float, float]:
        """``(w, h)`` in the scene, m."""
        return self.render_width, self.render_height

    def rotation(self) -> np.ndarray:
        """Local -> world rotation matrix ``(3, 3)``."""
        return vtf.SO3(np.asarray(self.wxyz, dtype=float)).as_matrix()

    def pixel_to_world(self, u: float, v: float, lift: float = 0.0) -> np.ndarray:
        """The world point ``(3,)`` m at image pixel ``(u, v)``, ``lift`` m towards the viewer."""
        (w, h), (W, H) = self.render_size, self.resolution
        local = np.array([(u / W - 0.5) * w, (v / H - 0.5) * h, -lift])
        return self.rotation() @ local + np.asarray(self.position, dtype=float)

    def viewer_pose(self, fov_rad: float, aspect: float, margin: float = 1.04) -> ViewerPose:
        """A viewer camera that looks square-on at the plane and just fits it in view.

        Args:
            fov_rad: vertical field of view of the browser camera, rad.
            aspect: canvas width / height.
            margin: >= 1, how much room to leave around the image.
        """
        w, h = self.render_size
        half = math.tan(fov_rad / 2.0)
        # Distance at which the height fits, and at which the width fits; take the larger.
        dist = margin * max(h / 2.0 / half, w / 2.0 / (half * max(aspect, 1e-6)))
        R = self.rotation()
        centre = np.asarray(self.position, dtype=float)
        return ViewerPose(
            position=centre - dist * R[:, 2],
            look_at=centre,
            up=-R[:, 1],
        )


class ViewerPose(NamedTuple):
    """A browser camera pose (world coordinates, m)."""

    position: np.ndarray
    """Camera position ``(3,)``."""
    look_at: np.ndarray
    """Point looked at ``(3,)``."""
    up: np.ndarray
    """Up direction ``(3,)``."""


class PixelHit(NamedTuple):
    """Where a click ray met the image plane."""

    u: float
    """Image column, px (may lie outside ``[0, W)``: check :attr:`inside`)."""
    v: float
    """Image row, px."""
    inside: bool
    """True when ``0 <= u < W`` and ``0 <= v < H``."""


def ray_to_pixel(
    ray_origin: tuple[float, float, float] | np.ndarray,
    ray_direction: tuple[float, float, float] | np.ndarray,
    plane: ImagePlane,
) -> PixelHit | None:
    """Intersect a click ray with the image plane (see the module docstring for the math).

    Args:
        ray_origin: ``(3,)`` world m.
        ray_direction: ``(3,)`` world (any length).
        plane: where the image is.

    Returns:
        The pixel, or None when the ray is parallel to the plane, the plane is behind
        the viewer, or an input is not finite.
    """
    o = np.asarray(ray_origin, dtype=float)
    d = np.asarray(ray_direction, dtype=float)
    if (
        o.shape != (3,)
        or d.shape != (3,)
        or not (np.all(np.isfinite(o)) and np.all(np.isfinite(d)))
    ):
        return None
    R = plane.rotation()
    o_l = R.T @ (o - np.asarray(plane.position, dtype=float))
    d_l = R.T @ d
    if abs(d_l[2]) < 1e-12:
        return None
    s = -o_l[2] / d_l[2]
    if s <= 0.0:
        return None
    x, y = (o_l + s * d_l)[:2]
    (w, h), (W, H) = plane.render_size, plane.resolution
    u, v = (x / w + 0.5) * W, (y / h + 0.5) * H
    return PixelHit(float(u), float(v), bool(0.0 <= u < W and 0.0 <= v < H))


def project_to_screen(
    point: np.ndarray, pose: ViewerPose, fov_rad: float, size_px: tuple[float, float]
) -> tuple[float, float]:
    """Pinhole projection of a world point into a canvas (three.js' perspective camera).

    Used by the browser tests to know where on the canvas an image pixel appears, from
    the pose the console set (not from the lagging ``client.camera`` state).

    Args:
        point: ``(3,)`` world m.
        pose: the browser camera pose.
        fov_rad: vertical field of view, rad.
        size_px: canvas ``(width, height)``, CSS px.

    Returns:
        ``(x, y)`` canvas CSS px from the top-left corner.
    """
    fwd = pose.look_at - pose.position
    fwd = fwd / np.linalg.norm(fwd)
    right = np.cross(fwd, pose.up)
    right = right / np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = np.asarray(point, dtype=float) - pose.position
    depth = rel @ fwd
    width, height = size_px
    f = (height / 2.0) / math.tan(fov_rad / 2.0)
    return width / 2.0 + f * (rel @ right) / depth, height / 2.0 - f * (rel @ up) / depth
