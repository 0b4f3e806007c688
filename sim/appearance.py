"""How the simulated instrument looks: colour-banded (the marker tracker's) or bare metal.

``markers``: the model as generated (saturated, flat-shaded bands; sim/mjcf_robot.py).
``metal``: the same model, bands and roll stripe hidden, every robot geom given a brushed
steel / nitinol material (specular highlights, laser-etched checker fields and a fine
speckle, as on real instruments) so that a point tracker without colour (Lucas-Kanade) has
texture to follow. Physics is identical: only visual attributes change, and the band
geoms stay in the model (hidden in a group that is not rendered) so the ground truth is
the same in both looks.
"""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np

Appearance = Literal["markers", "metal"]
"""The instrument's look."""

APPEARANCES: tuple[str, ...] = ("markers", "metal")

HIDDEN_GROUP = 3
"""Geom group not rendered by the default ``MjvOption`` (groups 0-2 are)."""

_TEXTURE = "robot_metal_tex"
_MATERIAL = "robot_metal"
_SHAFT_MATERIAL = "robot_shaft_metal"


_FACE_PX = 96
"""Side of one cube-texture face, texels."""
_FACE_CELLS = 3
"""Checker fields per face side. The builtin checker's 2 left the face turned to the camera
one field wide on the EndoWrist's links, its edges running round the shaft where a roll does
not move them, so LK followed the silhouette more than the material (``ddpmi bench track
--frames 300``, EndoWrist clean: 1.63 px RMS against the surface with 2, 0.90 with 3;
docs/cameras.md)."""
_SPECKLE = 0.1
"""Share of texels that are dark marks."""
_LIGHT = (0.78, 0.79, 0.80)
_DARK = (0.36, 0.37, 0.39)
_MARK = (0.15, 0.15, 0.16)


def etched_cube_texture(seed: int = 0) -> np.ndarray:
    """RGB texels ``(6 F, F, 3) uint8`` of a cube texture (MuJoCo's layout: the six faces
    stacked), each face a ``_FACE_CELLS``² checker of light and dark fields with speckle."""
    rng = np.random.default_rng(seed)
    row, col = np.mgrid[0:_FACE_PX, 0:_FACE_PX] * _FACE_CELLS // _FACE_PX
    checker = ((row + col) % 2).astype(bool)
    faces = []
    for _ in range(6):
        face = np.where(checker[..., None], np.array(_DARK), np.array(_LIGHT))
        face[rng.random(checker.shape) < _SPECKLE] = _MARK
        faces.append(face)
    return np.round(255 * np.concatenate(faces)).astype(np.uint8)


def check_appearance(appearance: str) -> Appearance:
    """``appearance`` if known; raises ValueError naming the choices otherwise."""
    if appearance not in APPEARANCES:
        raise ValueError(f"instrument appearance must be one of {APPEARANCES}, got {appearance!r}")
    return appearance  # type: ignore[return-value]


def apply_appearance(
    spec: mujoco.MjSpec, appearance: Appearance, robot_root: str = "shaft"
) -> None:
    """Restyle the robot under body ``robot_root`` in ``spec`` (before compiling)."""
    if check_appearance(appearance) == "markers":
        return
    # A cube texture wraps every primitive geom: each face a checker of light and dark etched
    # fields, so every view of a link, the face turned to the camera included, has corners
    # that move with the material when the instrument rolls, and a fine speckle.
    data = etched_cube_texture()
    texture = spec.add_texture(
        name=_TEXTURE,
        type=mujoco.mjtTexture.mjTEXTURE_CUBE,
        width=data.shape[1],
        height=data.shape[0],
        nchannel=3,
    )
    texture.data = data.tobytes()
    mat = spec.add_material(name=_MATERIAL, specular=0.9, shininess=0.8, reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = _TEXTURE
    mat.texrepeat = [2, 2]
    spec.add_material(name=_SHAFT_MATERIAL, rgba=[0.22, 0.22, 0.24, 1], specular=0.8, shininess=0.6)
    root = spec.body(robot_root)
    for body in [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]:
        for geom in body.geoms:
            if geom.name.startswith("band_") or geom.name == "roll_stripe":
                geom.group = HIDDEN_GROUP
            elif geom.name == "shaft":
                geom.material = _SHAFT_MATERIAL
            else:
                geom.material = _MATERIAL
                geom.rgba = [1, 1, 1, 1]
