"""From the controlled inputs to the MuJoCo actuators: the instrument's drive.

Inputs ``q`` (what the arm protocol exposes):

* ``cm3``: ``(tendon_a m, tendon_b m, roll rad)``: each tendon input is the cable pulled in
  at the drive (positive = pull, negative = pay out) by its own actuation disc; tendon A
  bends the tip towards ``-z``. The two discs are coupled by an actuator fact, the paper's
  ``A θ <= b``: the antagonistic pair never both goes slack,
  ``tendon_a + tendon_b >= 2 (s - p)`` (:func:`cable_pair_coupling`; sim/models/README.md).
* ``endowrist5``: ``(wrist_pitch rad, wrist_yaw rad, roll rad)``: the dVRK wrist joints; the
  drive converts a wrist angle to an antagonistic cable pair, ``Δc = ±d θ`` (``d`` = tendon
  offset, the arc a cable travels per radian of bend).

Drive model (per control period the arm updates a setpoint; per physics step the motor
moves towards it at a bounded rate, as the dVRK's motors do):

.. math::
    m_{k+1} = m_k + \\mathrm{clip}(q_{sp} - m_k, -\\dot m_{max} \\Delta t, \\dot m_{max} \\Delta t)

    c_i = L_{0,i} + s - p - \\sigma_i\\, u_i(m)

with ``c_i`` the commanded length of cable ``i``, ``L_0`` its straight rest length, ``s`` the
slack (extra cable: a dead band of ``±s`` in which the cable carries no load), ``p`` the
pretension stretch, and ``u_i`` the cable pull (``σ_i`` = ±1 for the two cables of a pair).
Hysteresis is real dry friction on the cables (MuJoCo tendon ``frictionloss``), sized from
the requested loop width by :func:`friction_for_width`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from app.interfaces.arm import JointLimits
from sim.robots import RobotDesign, get_design

#: Width of the hysteresis loop in input space per newton of cable friction, in units of
#: 1 / kp (m per N x N/m). Measured on cm3 with a quasi-static triangle sweep (see
#: tests/sim/test_hysteresis.py): the drive must move 4 F / kp before a reversing cable
#: overcomes the friction of both cables (each cable's friction F is reversed, 2 F, and the
#: antagonist drive shares the load).
WIDTH_PER_FRICTION = 4.0


@dataclasses.dataclass(frozen=True)
class ActuationConfig:
    """Drive non-idealities and rates; ``None`` fields take the robot's default."""

    slack_m: float = 0.0
    """Extra length of every cable at the neutral input, m (a dead band ``±slack``, no load)."""
    hysteresis_m: float = 0.0
    """Width of the input-space hysteresis loop (tendon friction), m of cable travel."""
    pretension_m: float = 0.0
    """Cable stretch at the neutral input, m (tension = kp x pretension)."""
    cable_rate_m_per_s: float = 0.010
    """Motor slew limit on the cable inputs, m/s (docs/design/simulator.md: 10 mm/s)."""
    angle_rate_rad_per_s: float = 2.0
    """Motor slew limit on angular inputs (roll, wrist), rad/s (docs/design/simulator.md: 2 rad/s)."""

    def __post_init__(self) -> None:
        for field in ("slack_m", "hysteresis_m", "pretension_m"):
            if getattr(self, field) < 0 or getattr(self, field) > 0.002:
                raise ValueError(
                    f"ActuationConfig.{field} must be in [0, 2 mm], got {getattr(self, field)}"
                )
        if self.cable_rate_m_per_s <= 0 or self.angle_rate_rad_per_s <= 0:
            raise ValueError("ActuationConfig rates must be positive")


def default_actuation(robot: str) -> ActuationConfig:
    """The paper's robots: cm3 has hysteresis and slack; the EndoWrist has neither.

    cm3: 0.15 mm slack per cable (docs/design/simulator.md: the dead band is the flat zone) and a 0.3 mm
    loop from sheath friction (docs/design/simulator.md: 0.5 N gave ~0.4 mm; 0.3 mm keeps the loop visible but
    below the largest per-step command). EndoWrist: pretensioned (0.2 mm = 1 N per cable),
    no measurable hysteresis (paper: 'in contrast to the 5 mm instrument, the 3 mm manipulator
    shows hysteresis').
    """
    get_design(robot)
    if robot == "cm3":
        return ActuationConfig(slack_m=0.00015, hysteresis_m=0.0003, pretension_m=0.0)
    return ActuationConfig(slack_m=0.0, hysteresis_m=0.0, pretension_m=0.0002)


def resolve_actuation(robot: str, overrides) -> ActuationConfig:
    """The robot's default drive with a scene's ``[actuation]`` overrides (None = keep)."""
    base = default_actuation(robot)
    fields = {k: getattr(overrides, k) for k in ("slack_m", "hysteresis_m", "pretension_m")}
    return dataclasses.replace(base, **{k: v for k, v in fields.items() if v is not None})


def friction_for_width(design: RobotDesign, width_m: float) -> float:
    """Cable ``frictionloss`` (N) that gives an input-space loop of ``width_m``.

    ``F = width * kp / WIDTH_PER_FRICTION`` (see :data:`WIDTH_PER_FRICTION`).
    """
    return width_m * design.cable_kp_n_per_m / WIDTH_PER_FRICTION


@dataclasses.dataclass(frozen=True)
class InputSpec:
    """Names, units and limits of a robot's controlled inputs."""

    names: tuple[str, ...]
    """Input names."""
    units: tuple[str, ...]
    """``"m"`` or ``"rad"`` per input."""
    limits: JointLimits
    """Absolute limits."""
    home: np.ndarray
    """Start pose ``(n,)``: bent (roll is unobservable from a straight pose) and rolled a little."""
    jump_threshold: np.ndarray
    """``(n,)`` tracking tolerance: a ``servo_jp`` goal this far from the measured position faults."""
    sample_lower: np.ndarray
    """``(n,)`` lower corner of the box random poses are drawn from (targets, tests)."""
    sample_upper: np.ndarray
    """``(n,)`` upper corner of that box (roll kept within +/-0.8 rad so bands do not overlap)."""


def cable_pair_coupling(config: ActuationConfig) -> tuple[np.ndarray, np.ndarray]:
    """The cm3's actuator fact ``A q <= b``: its two cables never both go slack.

    Cable ``i`` carries load once its pull exceeds its free length, ``q_i >= s - p + δ_i``,
    where ``δ_i = ∓ d φ`` is the path change of the bent robot (the two cancel). Both cables
    slack (a straight, dead robot: every bending column of the Jacobian 0) needs
    ``q_a < s - p`` and ``q_b < s - p``; the half-plane ``q_a + q_b >= 2 (s - p)`` through
    that square's corner excludes it and keeps the slack band where one cable is loose.

    Returns:
        ``A (1, 3)``, ``b (1,)`` in the inputs ``(tendon_a m, tendon_b m, roll rad)``.
    """
    free = config.slack_m - config.pretension_m
    return np.array([[-1.0, -1.0, 0.0]]), np.array([-2.0 * free])


def sample_inputs(spec: InputSpec, rng: np.random.Generator, tries: int = 1000) -> np.ndarray:
    """A uniform random input ``(n,)`` of the sampling box that satisfies the coupling.

    Rejection sampling (the cm3's coupling keeps ~45 % of its box); falls back to the
    projection of the last draw (never reached with the built-in robots).
    """
    q = rng.uniform(spec.sample_lower, spec.sample_upper)
    for _ in range(tries):
        if (spec.limits.coupling_margin(q) >= 0.0).all():
            return q
        q = rng.uniform(spec.sample_lower, spec.sample_upper)
    return spec.limits.clip(q)


def input_spec(
    robot: str, home: np.ndarray | None = None, actuation: ActuationConfig | None = None
) -> InputSpec:
    """Controlled inputs of ``robot`` (limits keep every hinge inside its mechanical range).

    Args:
        robot: Robot name.
        home: Start pose override ``(n,)`` (clipped to the limits), or None for the default.
        actuation: The drive (sets the cm3's cable coupling); None: the robot's default.
    """
    spec = _input_spec(robot, actuation or default_actuation(robot))
    if home is None:
        return spec
    home = np.asarray(home, float)
    if home.shape != spec.home.shape:
        raise ValueError(f"home for {robot} needs {spec.home.size} values {spec.names}, got {home}")
    return dataclasses.replace(spec, home=spec.limits.clip(home))


def _input_spec(robot: str, actuation: ActuationConfig) -> InputSpec:
    if get_design(robot).planes == 1:
        A, b = cable_pair_coupling(actuation)
        free = max(actuation.slack_m - actuation.pretension_m, 0.0)
        return InputSpec(
            names=("tendon_a", "tendon_b", "roll"),
            units=("m", "m", "rad"),
            # +/-3 mm of cable: ~80 deg of bend with the drive stretch, ~6 N of cable force
            limits=JointLimits(
                np.array([-0.003, -0.003, -1.2]), np.array([0.003, 0.003, 1.2]), A, b
            ),
            # bent by 1.2 mm of loaded cable A, cable B paid out on the coupling's edge
            home=np.array([0.0012 + free, -0.0012 + free, 0.35]),
            jump_threshold=np.array([0.0005, 0.0005, 0.3]),
            sample_lower=np.array([-0.0026, -0.0026, -0.8]),
            sample_upper=np.array([0.0026, 0.0026, 0.8]),
        )
    return InputSpec(
        names=("wrist_pitch", "wrist_yaw", "roll"),
        units=("rad", "rad", "rad"),
        limits=JointLimits(np.array([-1.3, -1.3, -1.2]), np.array([1.3, 1.3, 1.2])),
        home=np.array([0.6, 0.0, 0.35]),
        jump_threshold=np.array([0.3, 0.3, 0.3]),
        sample_lower=np.array([-1.1, -1.1, -0.8]),
        sample_upper=np.array([1.1, 1.1, 0.8]),
    )


class Drive:
    """Motor positions with a slew limit, and the map to actuator controls."""

    def __init__(self, design: RobotDesign, config: ActuationConfig, rest_lengths: np.ndarray):
        """Args:
        design: The robot.
        config: Drive non-idealities.
        rest_lengths: ``(n_tendons,)`` straight cable lengths ``L0``, m (after ``mj_forward``).
        """
        self.design = design
        self.config = config
        self.rest = np.asarray(rest_lengths, dtype=float).copy()
        spec = _input_spec(design.name, config)
        self.rates = np.array(
            [
                config.cable_rate_m_per_s if u == "m" else config.angle_rate_rad_per_s
                for u in spec.units
            ]
        )
        """``(n,)`` motor slew limits, m/s or rad/s."""
        self.motor = np.zeros(len(spec.names))
        """Motor positions in input units, ``(n,)`` (what ``measured_js`` reports); 0 = straight."""

    def slew(self, setpoint: np.ndarray, dt: float) -> None:
        """Move the motors towards ``setpoint`` for ``dt`` seconds at the slew limit."""
        step = self.rates * dt
        self.motor = self.motor + np.clip(setpoint - self.motor, -step, step)

    def cable_pull(self, q: np.ndarray) -> np.ndarray:
        """``(n_tendons,)`` pull of each cable for inputs ``q``, m (positive shortens it)."""
        if self.design.planes == 1:
            return np.array([q[0], q[1]])
        d = self.design.tendon_offset_m
        return np.array([d * q[0], -d * q[0], d * q[1], -d * q[1]])

    def ctrl(self, q: np.ndarray | None = None) -> np.ndarray:
        """Actuator controls ``(n_tendons + 1,)``: cable lengths (m) then roll (rad)."""
        q = self.motor if q is None else q
        c = self.rest + self.config.slack_m - self.config.pretension_m - self.cable_pull(q)
        return np.concatenate([c, [q[-1]]])
