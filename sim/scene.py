"""Scene descriptions: what a ``sim/scenes/*.toml`` file says, as frozen dataclasses.

The file format is documented in ``sim/scenes/README.md``; :mod:`sim.scene_parse` reads and
validates it. All positions are metres in the world frame, whose origin is the robot base
(the start of the flexible section; the straight robot points along ``+x``, gravity ``-z``).
A scene holds one resolved :class:`SceneConfig` per robot (the per-robot tables of the file
override the common keys), so every scene works with both robots.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping

Vec3 = tuple[float, float, float]

SCENES_DIR = pathlib.Path(__file__).parent / "scenes"
"""Directory of the built-in scenes."""


def scene_path(name_or_path: str | pathlib.Path) -> pathlib.Path:
    """The file of a built-in scene name (``"free"``, ``"deformable_object:clamped"``) or a path.

    A path (contains ``/`` or ends in ``.toml``) is returned as given; a name is not checked
    for existence here (:func:`sim.scene_parse.load_scene` does that).
    """
    text = str(name_or_path)
    if isinstance(name_or_path, pathlib.Path) or "/" in text or text.endswith(".toml"):
        return pathlib.Path(text)
    return SCENES_DIR / f"{text.split(':', 1)[0]}.toml"


@dataclasses.dataclass(frozen=True)
class CameraSpec:
    """The (uncalibrated) scene camera; the controller never sees these numbers."""

    pos: Vec3
    """Nominal optical centre, m (world)."""
    lookat: Vec3
    """Point the optical axis passes through, m (world)."""
    up: Vec3
    """Approximate up direction of the image, world."""
    fovy_deg: float
    """Vertical field of view, deg."""
    resolution: tuple[int, int]
    """Default ``(width, height)``, px (``SimWorld(resolution=...)`` overrides it)."""
    pos_sigma_m: float
    """Std of the seeded random offset of the camera position, m (per axis)."""
    rot_sigma_deg: float
    """Std of the seeded random rotation of the camera, deg (per axis)."""
    fovy_sigma_deg: float
    """Std of the seeded random change of the field of view, deg."""


@dataclasses.dataclass(frozen=True)
class StiffnessSpec:
    """How an obstacle yields: rigid, a linear spring, or soft-then-stiff."""

    kind: str
    """``"rigid"``, ``"deformable"`` (linear spring + damper) or ``"variable"`` (soft to a depth, then stiff)."""
    stiffness_n_per_m: float
    """Spring constant, N/m (variable: the soft part; rod: cantilever end stiffness 3 EI / L^3)."""
    damping_ns_per_m: float
    """Damping, N s/m."""
    depth_m: float
    """Variable: travel of the soft part before the stiff part engages, m."""
    stiff_stiffness_n_per_m: float
    """Variable: stiffness added past ``depth_m``, N/m."""
    axes: str
    """Spring directions in the obstacle frame: any of ``"xyz"`` (``"z"`` = along the local normal)."""
    rotational_n_m_per_rad: float
    """Rotational springs about the obstacle's local x and y axes, N m/rad (0: none)."""
    mass_kg: float
    """Mass of the moving obstacle, kg (gravity-compensated: it rests where it was placed)."""
    travel_m: float
    """Mechanical end stop of each spring direction, +/- m."""


@dataclasses.dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle."""

    name: str
    """Unique name (MuJoCo body ``obs_<name>``)."""
    shape: str
    """``box``, ``sphere``, ``cylinder``, ``capsule``, ``ellipsoid``, ``mesh`` or ``rod``."""
    size: tuple[float, ...]
    """MuJoCo half-sizes, m (box 3; sphere 1; cylinder/capsule/rod radius + half-length; ellipsoid 3; mesh: scale 3)."""
    pos: Vec3
    """Centre, m (world)."""
    euler_deg: Vec3
    """Orientation, extrinsic x-y-z Euler angles, deg."""
    rgba: tuple[float, float, float, float]
    """Colour (keep saturation < 0.5 so no marker window matches it)."""
    friction: float
    """Sliding friction coefficient with the robot."""
    stiffness: StiffnessSpec
    """How it yields."""
    mesh_file: str | None
    """Mesh shape: absolute path of the .stl/.obj file."""
    segments: int
    """Rod: number of capsule segments."""
    boundary: str
    """Rod: ``"cantilever"`` (one end clamped) or ``"clamped"`` (both ends clamped)."""


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    """Which marker bands feed each feature role."""

    tip: str
    """Marker of the end-effector point."""
    curvature: tuple[str, str, str]
    """Three body points for the curvature feature."""
    s_shape: tuple[str, ...]
    """Five body points (two consecutive segments) for an S-shape feature; empty if unavailable."""


@dataclasses.dataclass(frozen=True)
class NoiseSpec:
    """Sensor imperfections."""

    pixel_sigma_px: float
    """Std of Gaussian noise on ground-truth feature points, px (headless mode)."""
    frame_drop_rate: float
    """Probability that a camera read returns no frame, 0..1."""
    latency_frames: int
    """Frames of delay between rendering and delivery."""


@dataclasses.dataclass(frozen=True)
class TargetSpec:
    """The tip target: fixed, or sampled by simulation."""

    mode: str
    """``"sample"`` or ``"fixed"``."""
    uv: tuple[float, float] | None
    """Fixed target, px, at the default resolution (scaled with the image)."""
    contact: str
    """Sampler: ``"required"`` (the robot must touch an obstacle on the way), ``"avoid"`` or ``"any"``."""
    margin_px: float
    """Sampled targets stay this far inside the image, px (at 320 x 240; scaled)."""
    min_move_px: float
    """Sampled targets are at least this far from the start tip, px (at 320 x 240; scaled)."""
    tries: int
    """Candidates simulated before giving up."""


@dataclasses.dataclass(frozen=True)
class RadiusSpec:
    """Range of sampled radius-of-curvature goals."""

    min_px: float
    """Smallest radius, px (at 320 x 240; scaled)."""
    max_px: float
    """Largest radius, px (at 320 x 240; scaled)."""


@dataclasses.dataclass(frozen=True)
class ActuationSpec:
    """Scene-level overrides of the drive (``None`` = the robot's default)."""

    slack_m: float | None
    """Cable slack, m."""
    hysteresis_m: float | None
    """Hysteresis loop width, m."""
    pretension_m: float | None
    """Cable pretension stretch, m."""


@dataclasses.dataclass(frozen=True)
class EnvironmentSpec:
    """Floor and background."""

    floor_z_m: float
    """Height of the floor plane, m (also keeps the far clipping plane sane)."""
    floor_rgba: tuple[float, float, float, float]
    """Floor colour (desaturated)."""


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """A scene resolved for one robot."""

    robot: str
    """The robot this configuration is for."""
    camera: CameraSpec
    """Camera."""
    obstacles: tuple[ObstacleSpec, ...]
    """Obstacles (may be empty)."""
    features: FeatureSpec
    """Feature roles."""
    noise: NoiseSpec
    """Noise."""
    target: TargetSpec
    """Target or sampler."""
    radius: RadiusSpec
    """Radius goal sampler."""
    home: tuple[float, ...] | None
    """Start pose override ``(n,)``, or None for the robot's default."""
    actuation: ActuationSpec
    """Drive overrides."""
    environment: EnvironmentSpec
    """Floor."""


@dataclasses.dataclass(frozen=True)
class Scene:
    """A loaded scene: one :class:`SceneConfig` per robot."""

    name: str
    """Scene name (file stem, plus ``:variant`` when a variant was chosen)."""
    file: str
    """The TOML file it came from."""
    description: str
    """One line for humans."""
    default_robot: str
    """Robot used when none is given."""
    variant: str | None
    """Chosen variant (e.g. a boundary condition), or None."""
    variants: tuple[str, ...]
    """Variants the file offers."""
    configs: Mapping[str, SceneConfig]
    """Robot name -> resolved configuration."""

    def config(self, robot: str | None = None) -> SceneConfig:
        """The configuration for ``robot`` (default: :attr:`default_robot`)."""
        robot = robot or self.default_robot
        try:
            return self.configs[robot]
        except KeyError:
            raise ValueError(
                f"unknown robot {robot!r}; expected one of {tuple(self.configs)}"
            ) from None
