"""The paper's two continuum manipulators: design constants with their provenance.

Both robots are chains of rigid capsule links on elastic hinges (hinge stiffness
``k = N * EI / L`` for ``N`` links over a flexible length ``L``), bent by pull-only spatial
tendons routed through one site per link, on a rigid shaft that rolls
(recipe and measurements: docs/design/simulator.md). The MJCF files in
``sim/models/`` are generated from these designs by :mod:`sim.mjcf_robot`.

Frames: the robot base (the distal end of the rigid shaft, where the flexible section
starts) is the world origin; the shaft runs along ``-x`` behind it and the straight robot
points along ``+x``; gravity is ``-z``. Positive pitch (or tendon A) bends the tip towards
``-z``; positive yaw bends it towards ``+y``; roll turns the shaft about ``+x``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from app.interfaces.robots import ROBOTS  # the registry; designs below, one per name
from sim.markers import MarkerSpec, make_marker


@dataclasses.dataclass(frozen=True)
class RobotDesign:
    """Geometry, stiffness and drive constants of one robot (all SI units)."""

    name: str
    """Robot name, one of :data:`ROBOTS`."""
    description: str
    """One line for humans."""
    n_links: int
    """Number of rigid links the flexible section is split into."""
    flex_length_m: float
    """Length of the flexible section, m."""
    radius_m: float
    """Outer radius of the flexible section and of the shaft, m."""
    planes: int
    """1: one hinge per link (bends in the x-z plane); 2: a pitch and a yaw hinge per link."""
    hinge_range_deg: float
    """Mechanical range of each hinge, +/- deg."""
    bending_ei_nm2: float
    """Bending stiffness EI of the flexible section, N m^2 (sets the hinge stiffness N*EI/L)."""
    link_mass_kg: float
    """Mass of one link, kg."""
    hinge_damping: float
    """Viscous damping per hinge, N m s/rad."""
    hinge_armature: float
    """Rotor-like inertia added to each hinge, kg m^2 (numerical, see :data:`DESIGN_NOTES`)."""
    tendon_offset_m: float
    """Distance of each tendon from the axis, m."""
    cable_kp_n_per_m: float
    """Stiffness of cable plus drive (position actuator gain), N/m."""
    cable_kv_ns_per_m: float
    """Velocity gain of the tendon drive, N s/m (damps cable vibration)."""
    cable_max_force_n: float
    """Largest pull of one cable, N (pull-only: the force range is [-max, 0])."""
    shaft_length_m: float
    """Visible length of the rigid shaft behind the flexible section, m."""
    roll_kp: float
    """Roll drive stiffness, N m/rad."""
    roll_kv: float
    """Roll drive damping, N m s/rad."""
    roll_armature: float
    """Inertia of the roll drive train, kg m^2."""
    band_length_m: float
    """Length of a marker band along the axis, m."""
    markers: tuple[MarkerSpec, ...]
    """Marker bands from base to tip (the last one is the tip)."""
    curvature: tuple[str, str, str]
    """Marker names of the three body points used for curvature."""
    s_shape: tuple[str, ...]
    """Marker names of the five body points for the S-shape feature (empty: not available)."""

    @property
    def link_length_m(self) -> float:
        """Length of one link, m."""
        return self.flex_length_m / self.n_links

    @property
    def hinge_stiffness(self) -> float:
        """Stiffness of one hinge, ``k = N EI / L``, N m/rad."""
        return self.n_links * self.bending_ei_nm2 / self.flex_length_m

    @property
    def n_tendons(self) -> int:
        """2 tendons per bending plane."""
        return 2 * self.planes

    def tendon_offsets(self) -> np.ndarray:
        """``(n_tendons, 3)`` site offsets from the axis (link frame), m.

        Order: for planes = 1 ``(A at -z, B at +z)``; for planes = 2 ``(pitch -z, pitch +z,
        yaw +y, yaw -y)``, i.e. the first cable of each pair shortens for a positive bend.
        """
        d = self.tendon_offset_m
        rows = [(0.0, 0.0, -d), (0.0, 0.0, d)]
        if self.planes == 2:
            rows += [(0.0, d, 0.0), (0.0, -d, 0.0)]
        return np.array(rows)

    def marker(self, name: str) -> MarkerSpec:
        """The marker called ``name``."""
        for m in self.markers:
            if m.name == name:
                return m
        raise KeyError(
            f"{self.name} has no marker {name!r}; markers: {[m.name for m in self.markers]}"
        )


CM3 = RobotDesign(
    name="cm3",
    description="3.3 mm OD nitinol tendon-driven CM, 40 mm, one bending plane both ways, shaft roll",
    n_links=16,  # 16 links: tip deflection 5.57 mm vs 5.33 mm beam theory under 0.05 N
    flex_length_m=0.040,  # paper
    radius_m=0.00165,  # paper: 3.3 mm outer diameter
    planes=1,
    hinge_range_deg=30.0,  # notched nitinol segment: +/-30 deg per 2.5 mm link (assumed)
    # EI assumed: nitinol tube (E ~ 40 GPa austenite, I of a 3.3/1.8 mm tube ~ 5.3e-12 m^4 gives
    # 2e-4 N m^2) after the notching that makes it bend (2e-4 N m^2 -> 0.08 N m/rad per hinge).
    bending_ei_nm2=2e-4,
    # nitinol (6450 kg/m^3) x tube area pi/4 (3.3^2 - 1.8^2) mm^2 x 2.5 mm = 0.097 g per link
    link_mass_kg=1.0e-4,
    hinge_damping=4e-4,  # near critical with the armature below (settles in ~0.2 s)
    hinge_armature=1e-6,
    tendon_offset_m=0.0012,  # 1.2 mm (inside the 1.65 mm wall, outside the 0.9 mm channel)
    cable_kp_n_per_m=5000.0,  # cable + drive, 3 N stretches 0.6 mm
    cable_kv_ns_per_m=2.0,
    cable_max_force_n=20.0,  # dVRK instrument cables are rated for tens of N (assumed)
    shaft_length_m=0.050,
    roll_kp=0.5,
    roll_kv=0.02,
    roll_armature=2e-6,
    band_length_m=0.0012,  # docs/design/vision.md: 1.2 mm bands
    markers=(
        make_marker("m1", "yellow", 0.2),
        make_marker("m2", "cyan", 0.4),
        make_marker("m3", "red", 0.6),
        make_marker("m4", "blue", 0.8),
        make_marker("tip", "green", 1.0, role="tip"),
    ),
    curvature=("m1", "m3", "tip"),
    s_shape=("m1", "m2", "m3", "m4", "tip"),
)

ENDOWRIST5 = RobotDesign(
    name="endowrist5",
    description="5 mm snake-style EndoWrist: 14 mm wrist bending in two planes on a rolling shaft",
    n_links=7,  # 7 x 2 hinges, +/-20 deg each (a disc-stack wrist, 2 mm per disc)
    flex_length_m=0.014,  # paper: 'The flexible part of the instrument is 14 mm long'
    radius_m=0.0025,  # 5 mm instrument
    planes=2,
    hinge_range_deg=20.0,
    bending_ei_nm2=4e-5,  # assumed: 4e-5 N m^2 -> 0.02 N m/rad per hinge
    link_mass_kg=2.0e-4,  # stainless disc 5 mm x 2 mm with lumens, ~0.2 g (assumed)
    hinge_damping=2e-4,
    hinge_armature=1e-6,
    tendon_offset_m=0.0018,  # 1.8 mm
    cable_kp_n_per_m=5000.0,
    cable_kv_ns_per_m=2.0,
    cable_max_force_n=20.0,
    shaft_length_m=0.040,
    roll_kp=0.5,
    roll_kv=0.02,
    roll_armature=4e-6,
    band_length_m=0.0012,
    markers=(
        make_marker("m1", "yellow", 0.25),
        make_marker("m2", "cyan", 0.5),
        make_marker("m3", "blue", 0.75),
        make_marker("tip", "green", 1.0, role="tip"),
    ),
    curvature=("m1", "m2", "tip"),
    s_shape=(),
)

DESIGNS: dict[str, RobotDesign] = {d.name: d for d in (ENDOWRIST5, CM3)}
"""Robot name -> design."""

DESIGN_NOTES = """\
Hinge armature (1e-6 kg m^2) is numerical: 0.1 g links on 0.08 N m/rad hinges would ring at
~1.4 kHz, far above what a 2 ms step resolves; the armature lowers it to ~45 Hz. It changes
only transients, never the quasi-static poses the controller sees (15 Hz loop).
Bands are visual only (no collision, no mass)."""


def get_design(robot: str) -> RobotDesign:
    """The design of ``robot``; raises ``ValueError`` naming the valid robots."""
    try:
        return DESIGNS[robot]
    except KeyError:
        raise ValueError(f"unknown robot {robot!r}; expected one of {ROBOTS}") from None


def max_bend_rad(design: RobotDesign) -> float:
    """Largest total bend the hinge ranges allow in one plane, rad."""
    return design.n_links * math.radians(design.hinge_range_deg)
