"""Simulator truth: feature roles, robot-obstacle contact, and the geometry for a 3-D viewer."""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from sim.build import BuiltModel, root_child
from sim.markers import MarkerSpec
from sim.scene import FeatureSpec

ROLES = ("tip", "curvature", "s_shape")
"""Feature roles :func:`feature_indices` knows."""

CONTACT_FORCE_MIN_N = 1e-6
"""A contact counts when its normal force exceeds this, N (or it penetrates)."""


def feature_indices(
    markers: tuple[MarkerSpec, ...], spec: FeatureSpec, role: str, robot: str
) -> tuple[int, ...]:
    """Indices into ``markers`` of the points of ``role``.

    Raises:
        ValueError: Unknown role, or a role this robot has no points for.
    """
    names = [m.name for m in markers]
    if role == "tip":
        chosen: tuple[str, ...] = (spec.tip,)
    elif role == "curvature":
        chosen = spec.curvature
    elif role == "s_shape":
        chosen = spec.s_shape
        if not chosen:
            raise ValueError(f"{robot} has no s_shape points (5 bands needed; it has {names})")
    else:
        raise ValueError(f"unknown feature role {role!r}; expected one of {ROLES}")
    return tuple(names.index(n) for n in chosen)


class ContactInfo(NamedTuple):
    """Robot contact with one obstacle."""

    force_n: float
    """Sum of normal contact forces, N."""
    penetration_m: float
    """Deepest penetration, m (0 when apart)."""
    in_contact: bool
    """True when touching."""


def _robot_contacts(model: mujoco.MjModel, data: mujoco.MjData, built: BuiltModel):
    """Yield ``(contact index, obstacle index)`` for robot-obstacle contacts."""
    if data.ncon == 0:
        return
    owner = built.geom_owner
    geoms = data.contact.geom[: data.ncon]
    o1, o2 = owner[geoms[:, 0]], owner[geoms[:, 1]]
    for i in np.nonzero(((o1 == -2) & (o2 >= 0)) | ((o2 == -2) & (o1 >= 0)))[0]:
        yield int(i), int(max(o1[i], o2[i]))


def _normal_force(model: mujoco.MjModel, data: mujoco.MjData, i: int) -> float:
    f = np.zeros(6)
    mujoco.mj_contactForce(model, data, i, f)
    return float(f[0])


def robot_contact(model: mujoco.MjModel, data: mujoco.MjData, built: BuiltModel) -> bool:
    """True when any robot geom touches an obstacle (penetrating or pushing)."""
    for i, _ in _robot_contacts(model, data, built):
        if data.contact.dist[i] < 0 or _normal_force(model, data, i) > CONTACT_FORCE_MIN_N:
            return True
    return False


def contact_info(
    model: mujoco.MjModel, data: mujoco.MjData, built: BuiltModel
) -> dict[str, ContactInfo]:
    """Obstacle name -> :class:`ContactInfo` for every obstacle of the scene."""
    names = list(built.obstacle_geoms)
    force = np.zeros(len(names))
    depth = np.zeros(len(names))
    for i, k in _robot_contacts(model, data, built):
        force[k] += max(_normal_force(model, data, i), 0.0)
        depth[k] = max(depth[k], -float(data.contact.dist[i]))
    return {
        n: ContactInfo(
            float(force[k]), float(depth[k]), bool(force[k] > CONTACT_FORCE_MIN_N or depth[k] > 0)
        )
        for k, n in enumerate(names)
    }


class GeomInfo(NamedTuple):
    """One geom for a 3-D viewer (world frame)."""

    name: str
    """Geom name ('' if unnamed)."""
    kind: str
    """``"robot"`` or ``"obstacle"``."""
    type: str
    """``box``, ``sphere``, ``capsule``, ``cylinder``, ``ellipsoid``, ``mesh`` or ``plane``."""
    size: np.ndarray
    """MuJoCo half-sizes ``(3,)``, m."""
    pos: np.ndarray
    """Centre ``(3,)``, m."""
    quat: np.ndarray
    """Orientation ``(4,)`` (w, x, y, z)."""
    rgba: np.ndarray
    """Colour ``(4,)``."""
    vertices: np.ndarray | None = None
    """Mesh only: ``(V, 3)`` vertices in the geom frame, m."""
    faces: np.ndarray | None = None
    """Mesh only: ``(F, 3)`` vertex indices."""


_TYPE_NAMES = {
    int(v): k.removeprefix("mjGEOM_").lower() for k, v in mujoco.mjtGeom.__members__.items()
}


def geometry(model: mujoco.MjModel, data: mujoco.MjData, built: BuiltModel) -> list[GeomInfo]:
    """Every robot geom (links, bands, stripe) and obstacle geom at the current pose."""
    robot_root = model.body("shaft").id
    obstacle = {int(g) for gs in built.obstacle_geoms.values() for g in gs}
    out = []
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        if g in obstacle:
            kind = "obstacle"
        elif body != 0 and root_child(model, body) == robot_root:
            kind = "robot"
        else:
            continue
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        mat = model.geom_matid[g]
        rgba = (
            model.mat_rgba[mat]
            if mat >= 0 and np.allclose(model.geom_rgba[g], 0.5)
            else model.geom_rgba[g]
        )
        verts = faces = None
        gtype = _TYPE_NAMES.get(int(model.geom_type[g]), "unknown")
        if gtype == "mesh":
            mid = model.geom_dataid[g]
            va, vn = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
            fa, fn = model.mesh_faceadr[mid], model.mesh_facenum[mid]
            verts, faces = (
                model.mesh_vert[va : va + vn].copy(),
                model.mesh_face[fa : fa + fn].copy(),
            )
        out.append(
            GeomInfo(
                name=model.geom(g).name,
                kind=kind,
                type=gtype,
                size=model.geom_size[g].copy(),
                pos=data.geom_xpos[g].copy(),
                quat=quat,
                rgba=np.array(rgba, float),
                vertices=verts,
                faces=faces,
            )
        )
    return out
