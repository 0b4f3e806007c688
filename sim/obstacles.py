"""Obstacles as MuJoCo bodies: rigid, spring-mounted (known N/m), soft-then-stiff, or a soft rod.

Why springs on joints rather than soft contacts (docs/design/simulator.md): MuJoCo's
contact softness (solref/solimp) is mass-normalised and nonlinear, so it cannot be set in N/m,
and a large penetration hides the markers inside the obstacle. A rigid-contact body on slide
joints with ``stiffness`` k deflects at exactly k N/m. ``gravcomp = 1`` keeps it where it was
placed (without it a 20 g plate sagged 2 of its 3 mm travel).

Contact: every obstacle geom has ``priority = 1`` so its stiff solref/solimp win over the
robot's defaults (otherwise "rigid" plates go soft); steady penetration ~0.02 mm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.scene import ObstacleSpec

OBSTACLE_SOLREF = (0.004, 1.0)
"""Contact time constant (s) and damping ratio of obstacle contacts: stiff, critically damped."""
OBSTACLE_SOLIMP = (0.99, 0.999, 0.0002, 0.5, 2.0)
"""Contact impedance: nearly hard from 0.2 mm penetration on."""
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 2, 3
"""Obstacles collide with the robot (contype 1) and with each other."""

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def body_name(obstacle: str, segment: int | None = None) -> str:
    """MuJoCo body name of an obstacle (or of one rod segment)."""
    return f"obs_{obstacle}" if segment is None else f"obs_{obstacle}__seg{segment}"


def _euler_quat(euler_deg: tuple[float, float, float]) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(np.asarray(euler_deg, float)), "XYZ")
    return list(quat)


def _geom_kwargs(o: ObstacleSpec) -> dict:
    return dict(
        rgba=list(o.rgba),
        friction=[o.friction, 0.005, 0.0001],
        contype=OBSTACLE_CONTYPE,
        conaffinity=OBSTACLE_CONAFFINITY,
        condim=3,
        priority=1,
        solref=list(OBSTACLE_SOLREF),
        solimp=list(OBSTACLE_SOLIMP),
    )


def _add_springs(spec: mujoco.MjSpec, body: mujoco.MjsBody, o: ObstacleSpec) -> None:
    """Slide (and optional rotational) springs of a deformable or variable obstacle."""
    s = o.stiffness
    for axis in s.axes:
        body.add_joint(
            name=f"{body.name}__slide_{axis}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=list(_AXES[axis]),
            stiffness=s.stiffness_n_per_m,
            damping=s.damping_ns_per_m,
            range=[-s.travel_m, s.travel_m],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    if s.rotational_n_m_per_rad > 0:
        for axis in "xy":
            body.add_joint(
                name=f"{body.name}__tilt_{axis}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=list(_AXES[axis]),
                stiffness=s.rotational_n_m_per_rad,
                # critical-ish damping of the tilt with a ~1e-4 kg m^2 body
                damping=max(2e-4, 0.02 * s.rotational_n_m_per_rad),
                range=[-0.3, 0.3],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
    if s.kind == "variable":
        # soft up to depth_m, then stiff: a fixed tendon on the first slide joint whose
        # spring has a dead band [-depth, +depth] (springlength = two values) and adds
        # stiff_stiffness beyond it (100 / 100 / 3029 N/m measured, docs/design/simulator.md)
        tendon = spec.add_tendon(
            name=f"{body.name}__cushion",
            stiffness=s.stiff_stiffness_n_per_m,
            springlength=[-s.depth_m, s.depth_m],
        )
        tendon.wrap_joint(f"{body.name}__slide_{s.axes[0]}", 1.0)


def _add_rod(spec: mujoco.MjSpec, o: ObstacleSpec) -> None:
    """A soft rod along the obstacle's local x: capsule segments on 2-axis elastic hinges.

    ``stiffness_n_per_m`` is the end stiffness of the rod as a cantilever, ``k = 3 EI / L^3``,
    so ``EI = k L^3 / 3`` and each of the ``N`` hinges gets ``N EI / L`` (the robot recipe).
    ``boundary = "clamped"`` also welds the far end to the world (midpoint stiffness
    ``192 EI / L^3``, 64x the cantilever end value).
    """
    radius, half = o.size
    length = 2 * half
    n = o.segments
    seg = length / n
    ei = o.stiffness.stiffness_n_per_m * length**3 / 3.0
    k_hinge = n * ei / length
    m_seg = o.stiffness.mass_kg / n
    # damping: time constant ~20 ms for the hinge with the segment's inertia about its end
    inertia = m_seg * seg**2 / 3 + 1e-7
    c_hinge = max(2.0 * np.sqrt(k_hinge * inertia), 0.02 * k_hinge)
    quat = _euler_quat(o.euler_deg)
    start = np.asarray(o.pos) - half * _rotate(quat, (1.0, 0.0, 0.0))
    parent = spec.worldbody.add_body(name=body_name(o.name), pos=list(start), quat=quat)
    for i in range(n):
        body = parent.add_body(
            name=body_name(o.name, i), pos=[0.0 if i == 0 else seg, 0.0, 0.0], gravcomp=1.0
        )
        for axis in "yz":
            body.add_joint(
                name=f"{body.name}__bend_{axis}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=list(_AXES[axis]),
                stiffness=k_hinge,
                damping=c_hinge,
                armature=1e-7,  # numerical, as the robot's hinges
                range=[-0.6, 0.6],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
        body.add_geom(
            name=f"{body.name}__geom",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, seg, 0, 0],
            size=[radius, 0, 0],
            mass=m_seg,
            **{**_geom_kwargs(o), "contype": 4, "conaffinity": 1},  # no rod self-contact
        )
        parent = body
    if o.boundary == "clamped":
        spec.add_equality(
            name=f"{body_name(o.name)}__clamp",
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=parent.name,
            name2="world",
            solref=[0.004, 1.0],
            # anchor at the body origin; zero relpose quaternion = keep the qpos0 pose;
            # torquescale 1. (MjSpec's raw default puts the anchor 1 m away: a pin, not a clamp)
            data=[0.0] * 10 + [1.0, 0.0],
        )


def _rotate(quat: list[float], v: tuple[float, float, float]) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, float), np.asarray(quat, float))
    return out


def add_obstacle(spec: mujoco.MjSpec, o: ObstacleSpec) -> None:
    """Add obstacle ``o`` to ``spec``."""
    if o.shape == "rod":
        _add_rod(spec, o)
        return
    moving = o.stiffness.kind != "rigid"
    body = spec.worldbody.add_body(
        name=body_name(o.name),
        pos=list(o.pos),
        quat=_euler_quat(o.euler_deg),
        gravcomp=1.0 if moving else 0.0,
    )
    kwargs = _geom_kwargs(o)
    if moving:
        kwargs["mass"] = o.stiffness.mass_kg
    if o.shape == "mesh":
        mesh_name = f"{body_name(o.name)}__mesh"
        spec.add_mesh(name=mesh_name, file=o.mesh_file, scale=list(o.size))
        body.add_geom(
            name=f"{body.name}__geom", type=_GEOM_TYPES["mesh"], meshname=mesh_name, **kwargs
        )
    else:
        size = list(o.size) + [0.0] * (3 - len(o.size))
        body.add_geom(name=f"{body.name}__geom", type=_GEOM_TYPES[o.shape], size=size, **kwargs)
    if moving:
        _add_springs(spec, body, o)
