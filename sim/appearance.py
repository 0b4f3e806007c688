"""How the simulated instrument looks: colour-banded (the marker tracker's) or bare metal.

``markers``: the model as generated (saturated, flat-shaded bands; sim/mjcf_robot.py).
``metal``: the same model, bands and roll stripe hidden, every robot geom given a brushed
steel / nitinol material (specular highlights, a fine random speckle and laser-etched
rings as on real instruments) so that a point tracker without colour (Lucas-Kanade) has
texture to follow. Physics is identical: only visual attributes change, and the band
geoms stay in the model (hidden in a group that is not rendered) so the ground truth is
the same in both looks.
"""

from __future__ import annotations

from typing import Literal

import mujoco

Appearance = Literal["markers", "metal"]
"""The instrument's look."""

APPEARANCES: tuple[str, ...] = ("markers", "metal")

HIDDEN_GROUP = 3
"""Geom group not rendered by the default ``MjvOption`` (groups 0-2 are)."""

_TEXTURE = "robot_metal_tex"
_MATERIAL = "robot_metal"
_SHAFT_MATERIAL = "robot_shaft_metal"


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
    # A cube texture wraps every primitive geom: the checker gives each link alternating
    # light and dark etched fields with corners (texture in both image directions) and the
    # random marks a fine speckle on the satin steel.
    spec.add_texture(
        name=_TEXTURE,
        type=mujoco.mjtTexture.mjTEXTURE_CUBE,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.78, 0.79, 0.80],
        rgb2=[0.36, 0.37, 0.39],
        mark=mujoco.mjtMark.mjMARK_RANDOM,
        random=0.25,
        markrgb=[0.15, 0.15, 0.16],
        width=64,
        height=64,
    )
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
