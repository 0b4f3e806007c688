"""Surface points under pixels: the truth a point tracker (Lucas-Kanade) follows.

A point tracker given a pixel follows the patch of surface seen there, not a marker band's
centroid (:meth:`sim.world.SimWorld.true_points`): on a rolling, bending instrument the two
part by a few px. :func:`pin` casts the camera ray through each pixel, takes the first
rendered robot geom it hits and stores the hit point in that geom's body frame (pinned to
the body, so it moves and turns with the link); :func:`project` gives its pixel at any
later state, :func:`visible` whether the camera still sees it (test and benchmark oracle
only).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from sim.build import root_child
from sim.projection import PinholeCamera

RENDERED_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)
"""Geom groups the scene camera renders (``MjvOption``'s default; hidden bands are group 3)."""

VISIBLE_TOL_M = 2e-5
"""A pinned point is visible when the first hit on its ray is this close to it, m."""


class PinnedPoints(NamedTuple):
    """Points fixed on the robot's bodies."""

    body: np.ndarray
    """``(M,)`` body id each point is pinned to; -1 where the pixel showed no robot surface."""
    local: np.ndarray
    """``(M, 3)`` position in that body's frame, m (NaN rows where ``body`` is -1)."""


def _ray(cam: PinholeCamera, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera centre ``(3,)`` m and unit world directions ``(M, 3)`` through ``pixels`` px."""
    f, c = cam.K[0, 0], cam.K[:2, 2]
    d_cam = np.column_stack([(pixels - c) / f, np.ones(len(pixels))])
    d_world = d_cam @ cam.R  # R^T d for each row
    return -cam.R.T @ cam.t, d_world / np.linalg.norm(d_world, axis=1, keepdims=True)


def _first_hit(
    model: mujoco.MjModel, data: mujoco.MjData, origin: np.ndarray, direction: np.ndarray
) -> tuple[int, float]:
    """``(geom id, distance m)`` of the first rendered geom on the ray; ``(-1, inf)`` if none."""
    geom = np.array([-1], dtype=np.int32)
    dist = mujoco.mj_ray(model, data, origin, direction, RENDERED_GROUPS, 1, -1, geom)
    return int(geom[0]), (float(dist) if dist >= 0 else np.inf)


def pin(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    cam: PinholeCamera,
    pixels: np.ndarray,
    robot_root: int,
) -> PinnedPoints:
    """Pin the robot surface seen at ``pixels`` ``(M, 2)`` px to its bodies.

    Args:
        model: The compiled scene.
        data: Its state (after ``mj_forward``).
        cam: The scene camera at that state.
        pixels: Our pixel convention (pixel ``i`` covers ``[i, i + 1)``); NaN rows stay unpinned.
        robot_root: Body id of the robot's root (a direct child of the world): a hit on
            another body (floor, obstacle) leaves the point unpinned.
    """
    pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
    body = np.full(len(pixels), -1, dtype=int)
    local = np.full((len(pixels), 3), np.nan)
    ok = np.isfinite(pixels).all(axis=1)
    origin, dirs = _ray(cam, np.where(ok[:, None], pixels, 0.0))
    for i in np.flatnonzero(ok):
        geom, dist = _first_hit(model, data, origin, dirs[i])
        if geom < 0 or root_child(model, int(model.geom_bodyid[geom])) != robot_root:
            continue
        b = int(model.geom_bodyid[geom])
        hit = origin + dist * dirs[i]
        body[i] = b
        local[i] = data.xmat[b].reshape(3, 3).T @ (hit - data.xpos[b])
    return PinnedPoints(body, local)


def world_positions(data: mujoco.MjData, pinned: PinnedPoints) -> np.ndarray:
    """``(M, 3)`` world positions of the pinned points now, m (NaN rows for unpinned)."""
    out = np.full((len(pinned.body), 3), np.nan)
    for i in np.flatnonzero(pinned.body >= 0):
        b = pinned.body[i]
        out[i] = data.xpos[b] + data.xmat[b].reshape(3, 3) @ pinned.local[i]
    return out


def project(data: mujoco.MjData, cam: PinholeCamera, pinned: PinnedPoints) -> np.ndarray:
    """``(M, 2)`` px of the pinned points now (NaN rows for unpinned)."""
    return cam.project(world_positions(data, pinned))


def visible(
    model: mujoco.MjModel, data: mujoco.MjData, cam: PinholeCamera, pinned: PinnedPoints
) -> np.ndarray:
    """``(M,) bool``: the camera sees each pinned point now (nothing in front of it)."""
    points = world_positions(data, pinned)
    origin = -cam.R.T @ cam.t
    out = np.zeros(len(points), dtype=bool)
    for i in np.flatnonzero(np.isfinite(points).all(axis=1)):
        ray = points[i] - origin
        dist = float(np.linalg.norm(ray))
        _, hit = _first_hit(model, data, origin, ray / dist)
        out[i] = hit >= dist - VISIBLE_TOL_M
    return out
