"""Build the parts of a session: the MuJoCo simulator (default) or a CRTK arm.

The engine never imports MuJoCo or ROS itself; it receives :class:`SessionParts` from
here, and a factory (robot, scene, seed) -> parts for ``ChooseSession``.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Literal

import numpy as np

from app.backend.parts import PartsFactory, SessionParts
from app.backend.sources import TrackedSource, TruthSource


@dataclasses.dataclass(frozen=True)
class SimOptions:
    """How the simulated session is run."""

    render: bool = True
    """Close the loop through the rendered camera and the marker tracker (False: ground truth)."""
    realtime: bool = False
    """Physics in its own thread at wall-clock speed (the console); False: lockstep."""
    control_hz: float = 15.0
    """Control rate, Hz (one lockstep advance is one control period)."""
    resolution: tuple[int, int] = (320, 240)
    """Camera image (width, height), px."""


def scene_text(scene: str) -> str | None:
    """The text of the scene file (built-in name or path), or None when unreadable."""
    try:
        from sim.scene import scene_path

        return pathlib.Path(scene_path(scene)).read_text()
    except Exception:  # noqa: BLE001 - text is informational only
        p = pathlib.Path(scene)
        return p.read_text() if p.is_file() else None


def sim_parts(robot: str, scene: str, seed: int, options: SimOptions | None = None) -> SessionParts:
    """A simulated session: :class:`sim.SimWorld` with its camera and a marker tracker.

    Raises:
        sim.SceneError: for a malformed or unknown scene.
        ValueError: for an unknown robot.
    """
    from app.backend.tracking import MarkerTracker
    from sim import SimWorld, load_scene

    opts = options or SimOptions()
    spec = load_scene(scene)
    world = SimWorld(
        spec,
        robot=robot,
        seed=seed,
        render=opts.render or opts.realtime,
        realtime=opts.realtime,
        control_period_s=1.0 / opts.control_hz,
        resolution=opts.resolution,
    )
    if opts.render:
        source = TrackedSource(world.camera, MarkerTracker.from_specs(world.markers))
    else:
        source = TruthSource(world, np.random.default_rng([seed, 7]))
    roles = {role: tuple(world.feature_indices(role)) for role in ("tip", "curvature")}
    return SessionParts(
        robot=robot,
        scene=scene,
        seed=seed,
        arm=world.arm,
        source=source,
        marker_names=tuple(m.name for m in world.markers),
        roles=roles,
        resolution=tuple(world.resolution),
        arm_kind="sim",
        world=world,
        scene_text=scene_text(scene),
        lockstep=not opts.realtime,
    )


def sim_factory(options: SimOptions | None = None) -> PartsFactory:
    """A (robot, scene, seed) -> parts factory for the simulator."""

    def build(robot: str, scene: str, seed: int) -> SessionParts:
        return sim_parts(robot, scene, seed, options)

    return build


def build_parts(
    arm: Literal["sim", "crtk"],
    robot: str,
    scene: str,
    seed: int,
    *,
    render: bool = True,
    realtime: bool = False,
    control_hz: float = 15.0,
    crtk_config: object | None = None,
) -> tuple[SessionParts, PartsFactory]:
    """Parts and a rebuild factory for ``--arm sim`` or ``--arm crtk``."""
    if arm == "sim":
        opts = SimOptions(render=render, realtime=realtime, control_hz=control_hz)
        factory = sim_factory(opts)
        return factory(robot, scene, seed), factory
    if arm == "crtk":
        from app.backend.crtk.session import crtk_factory

        factory = crtk_factory(crtk_config, render=render, control_hz=control_hz)
        return factory(robot, scene, seed), factory
    raise ValueError(f"arm must be 'sim' or 'crtk', got {arm!r}")
