"""A 3-D view of the simulated robot and obstacles beside the camera image, updated live.

Geometry comes from ``world.geometry()`` (:class:`sim.GeomInfo`: MuJoCo type, half-sizes,
world pose, colour, mesh data). Each geom becomes one mesh node under a scaled parent
frame, so the millimetre-sized robot appears at a readable size next to the image plane;
the per-tick update only moves nodes (position and orientation), it never resends meshes.
Hardware sessions (no simulator world) show no 3-D view.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import trimesh
import viser

from app.ui.pixel import ImagePlane

log = logging.getLogger(__name__)

ROOT = "/robot3d"
#: Size of the robot group's bounding box in the scene, as a fraction of the image width.
GROUP_FRACTION = 1.0
#: Gap between the image plane and the robot group, as a fraction of the image width.
GAP_FRACTION = 0.15
#: Side of an infinite MuJoCo plane when drawn, m (world units before scaling).
PLANE_SIDE_M = 0.1


def geom_mesh(g: Any) -> trimesh.Trimesh | None:
    """A mesh of one geom in its own frame (MuJoCo conventions: axes along local z)."""
    s = np.asarray(g.size, dtype=float)
    kind = g.type
    if kind == "box":
        return trimesh.creation.box(extents=2 * s)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=s[0])
    if kind == "capsule":
        return trimesh.creation.capsule(height=2 * s[1], radius=s[0], count=[12, 12])
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=s[0], height=2 * s[1], sections=16)
    if kind == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(s)
        return m
    if kind == "plane":
        sx = s[0] if s[0] > 0 else PLANE_SIDE_M / 2
        sy = s[1] if s[1] > 0 else PLANE_SIDE_M / 2
        return trimesh.creation.box(extents=(2 * sx, 2 * sy, 1e-4))
    if kind == "mesh" and g.vertices is not None and g.faces is not None:
        return trimesh.Trimesh(np.asarray(g.vertices), np.asarray(g.faces), process=False)
    return None


def _colour(rgba: np.ndarray) -> tuple[tuple[int, int, int], float | None]:
    rgba = np.clip(np.asarray(rgba, dtype=float), 0, 1)
    rgb = tuple(int(round(255 * x)) for x in rgba[:3])
    return rgb, (None if rgba[3] >= 0.999 else float(rgba[3]))  # type: ignore[return-value]


class Scene3D:
    """The robot group: built per session, moved per tick."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._handles: dict[str, Any] = {}
        self._root: Any = None
        self.centre = np.zeros(3)
        """Where the group's centre is in the scene, world m (the 3-D view looks at it)."""
        self.size = 0.0
        """Side of the group's bounding box in the scene, m."""
        self.updates = 0

    def build(self, world: Any, plane: ImagePlane) -> bool:
        """(Re)build from ``world.geometry()``; False (and nothing shown) without a world."""
        self.clear()
        if world is None or not hasattr(world, "geometry"):
            return False
        geoms = world.geometry()
        if not geoms:
            return False
        pos = np.array([g.pos for g in geoms], dtype=float)
        reach = np.array([float(np.max(g.size)) for g in geoms])
        lo, hi = (pos - reach[:, None]).min(0), (pos + reach[:, None]).max(0)
        extent = float(max(np.max(hi - lo), 1e-4))
        width = plane.render_width
        scale = GROUP_FRACTION * width / extent
        self.size = GROUP_FRACTION * width
        self.centre = np.asarray(plane.position, dtype=float) + np.array(
            [width / 2 + GAP_FRACTION * width + self.size / 2, 0.0, 0.0]
        )
        mid = (lo + hi) / 2
        self._root = self.server.scene.add_frame(
            ROOT, show_axes=False, scale=scale, position=tuple(self.centre - scale * mid)
        )
        # A floor grid just under the geometry gives the 3-D view depth cues.
        side = 1.4 * extent
        self._handles["__grid"] = self.server.scene.add_grid(
            f"{ROOT}/grid",
            width=side,
            height=side,
            cell_size=side / 10,
            plane="xy",
            position=(float(mid[0]), float(mid[1]), float(lo[2])),
            section_size=side / 2,
            cell_thickness=0.8,
            section_thickness=1.2,
            shadow_opacity=0.0,
        )
        for i, g in enumerate(geoms):
            mesh = geom_mesh(g)
            if mesh is None:
                continue
            rgb, opacity = _colour(g.rgba)
            key = g.name or f"{g.kind}{i}"
            self._handles[key] = self.server.scene.add_mesh_simple(
                f"{ROOT}/{g.kind}/{key}",
                np.asarray(mesh.vertices, np.float32),
                np.asarray(mesh.faces, np.uint32),
                color=rgb,
                opacity=opacity,
                cast_shadow=False,
                receive_shadow=False,
                wxyz=tuple(float(x) for x in g.quat),
                position=tuple(float(x) for x in g.pos),
            )
        return True

    def update(self, world: Any) -> None:
        """Move the nodes to the world's current pose."""
        if world is None or not self._handles:
            return
        for i, g in enumerate(world.geometry()):
            h = self._handles.get(g.name or f"{g.kind}{i}")
            if h is None:
                continue
            h.position = tuple(float(x) for x in g.pos)
            h.wxyz = tuple(float(x) for x in g.quat)
        self.updates += 1

    def clear(self) -> None:
        """Remove the group."""
        for h in self._handles.values():
            try:
                h.remove()
            except Exception:  # noqa: BLE001
                pass
        self._handles.clear()
        if self._root is not None:
            self._root.remove()
            self._root = None
