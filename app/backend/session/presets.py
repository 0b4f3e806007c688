"""Method presets: which controller configuration each ``--method`` means on each robot.

``paper`` is the paper-faithful configuration (Ĵ(0) all ones, β = 0.7, Λ = 2 1/s,
ε = 1 px, 15 Hz). ``ddpmi`` is our default: whatever ``ddpmi bench battery`` shows best
(see docs/benchmarks.md). Step bounds are per robot, in the arm's joint units, chosen well
below the dVRK's tracking-error tolerance (0.5 rad / 0.6 rad on the discs).

The baselines ``yip2014``, ``oracle`` and ``pmd`` (:mod:`app.control.baselines`) share the
paper's ε, filter and step box; :func:`controller_factory` builds them for the engine.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Literal, get_args

import numpy as np

from app.control.config import ControllerConfig, J0Config, paper_config

#: Baselines of the benchmark: Yip & Camarillo 2014, the true Jacobian, a nominal model.
BASELINES = ("yip2014", "oracle", "pmd")
#: Baselines that need the simulator (ground truth or its true camera).
SIM_ONLY = ("oracle", "pmd")
#: Settle time of the oracle's finite differences, s: 0.25 s matches 0.8 s to 1e-3 on
#: endowrist5 at a third of the cost (cm3 creeps under tendon friction at any setting).
ORACLE_SETTLE_S = 0.25
#: Every ``--method``: the two DD-PMI presets, then the baselines.
MethodName = Literal["ddpmi", "paper", "yip2014", "oracle", "pmd"]
METHODS: tuple[str, ...] = get_args(MethodName)
#: The preset every command uses unless told otherwise.
DEFAULT_METHOD: MethodName = "ddpmi"

#: Λ of ``ddpmi``, 1/s: a 2.5-step time constant at 15 Hz instead of the paper's 7.5, which against 0.3 px of pixel noise leaves ~0.1 px of noise on Γ_f; the
#: paper's lag drove bounded steps into limit cycles around the target (docs/method.md).
#: The oracle keeps 2 1/s, with which it reaches every sampled target (with 6 1/s it ended
#: at the roll limit on cm3/free seed 0).
FILTER_LAMBDA = 6.0
#: Forgetting factor of ``ddpmi``'s RLS estimate of Ĵ (memory ~10 updates): long enough
#: to average the pixel noise of a tip pressed into an obstacle, short enough to forget
#: the free-space Ĵ a few steps after contact (docs/method.md, the battery's candidates).
RLS_FORGETTING = 0.9

#: ``ddpmi`` re-probes on a stall only above its noise floor (min EDE of the stall window >
#: 1 std of it): the radius of the cm3's shape goal moves tens of px with 0.3 px of pixel
#: noise, a lucky best EDE set a "stall" every 15 steps and each re-probe cost ~18 steps
#: (20-seed battery, cm3/free shape median 112 -> 94 steps; targets unchanged).
STALL_NOISE_RATIO = 1.0

#: Per-robot joint-limit margin of ``ddpmi`` (fraction of the half range in which a step pays
#: up to 100 px² at the limit; app/control/limit_margin.py). The cm3 bends in one plane: a
#: target across the straight pose needs the bend to pass straight, where roll moves nothing,
#: and a Ĵ that overrated roll ran it to its 1.2 rad limit and trapped the tip (20-seed
#: battery: cm3 95-100 % -> 100 % in all nine experiments). The EndoWrist's two bending planes
#: reach every side without roll; a margin there only cost it (85-95 % in five experiments).
ROBOT_LIMIT_MARGIN: dict[str, float] = {"cm3": 0.25}  # weight capped at ‖e‖² (docs/method.md)

#: ``ddpmi``'s stall-armed joint-limit margin on every robot (the same term, switched on for
#: the rest of a goal once a stall finds an input within one step bound of its limit, with
#: this fraction of the half range; app/control/limit_margin.py). endowrist5/rigid_flat seed 3
#: (rendered) pressed on the plane with its pitch at the 1.3 rad limit, where its yaw and roll
#: columns turn parallel: 2.5 px short for 1500 steps and held as "unreachable" by the
#: console; armed, it converges (149 steps; the oracle: 88).
LIMIT_MARGIN_ON_STALL = 0.25

#: Share of the declared play ``ddpmi`` takes up when a step reverses an input (the cm3's
#: cables; app/control/play.py). Less than all of it, as the declared width is known to
#: ~10-15 % only (the simulator's loop is within 15 % of its setting, a real drive's no
#: better): crossing more than the play moves the tip by the excess at once (with all of it
#: the cm3 chattered across the play near some targets, 2-4 px a step, held by the engine's
#: jump gate), crossing less only delays the motion. 20-seed battery: 0.75 / 0.9 / 1.0 ->
#: 14 / 15 / 15 of 17 experiments at >= 98 % (docs/method.md).
BACKLASH_TAKEUP = 0.9

#: Window, steps, in which a take-up reversing the previous one halves that input's take-up
#: (app/control/play.py, ``TakeUpBrake``): the take-up had crossed more than the real play.
#: cm3/deformable_flat seed 17 chattered 0.27 mm each way across a target between the two
#: sides of the friction loop (12-18 px a jump, held by the tracker's jump gate, 1500 steps).
BACKLASH_CHATTER_STEPS = 10

#: ``ddpmi``'s probing move: two step bounds over two calls, then one settle call (three
#: calls a joint, as one bound and two settle calls took). One step bound moved the
#: EndoWrist's tip 0.4 px against 0.3 px of pixel noise per coordinate (signal/noise ~1:
#: the first step after the probe often had a wrong sign), and the simulated robots settle
#: within one call. 20-seed battery, `ddpmi` medians: EndoWrist free 79.5 -> 75.5, heart
#: 71.5 -> 59, rigid_flat 81.5 -> 75.5, air 72.5 unchanged; cm3 free 148 -> 108, shape 93 ->
#: 62.5, deformable_object 57.5 -> 52; cm3/deformable_convex seed 8 (1080 steps before, stuck
#: on the soft surface) no longer converges (docs/method.md). Raise the settle calls for a
#: robot or camera that lags more than one period.
PROBE_MOVE_CALLS = 2
PROBE_SETTLE_CALLS = 1

#: Per-robot |Δθ| bound of one control step, in the order of the arm's controlled inputs.
#: endowrist5: (wrist pitch rad, wrist yaw rad, roll rad); cm3: (tendon A m, tendon B m, roll rad).
ROBOT_STEP_MAX: dict[str, tuple[float, ...]] = {
    "endowrist5": (0.01, 0.01, 0.02),
    "cm3": (5e-5, 5e-5, 0.02),
}


#: Per-robot dead band of each input's drive at a reversal (an actuator fact, like the step
#: bound): the cm3's cables carry a 0.3 mm friction loop (sim/models/README.md); the
#: EndoWrist's pretensioned pairs have none.
ROBOT_BACKLASH: dict[str, tuple[float, ...]] = {"cm3": (3e-4, 3e-4, 0.0)}


def step_max_for(robot: str, n_joints: int) -> tuple[float, ...]:
    """The robot's per-step bound; a robot we do not know gets 0.01 per joint."""
    bound = ROBOT_STEP_MAX.get(robot)
    if bound is None or len(bound) != n_joints:
        return (0.01,) * n_joints
    return bound


def method_config(
    method: str,
    robot: str,
    n_joints: int,
    *,
    period_s: float = 1.0 / 15.0,
) -> ControllerConfig:
    """The controller configuration of ``method`` on ``robot`` (lockstep and real time alike:
    every ``ddpmi`` loop compensates the lag of its frames).

    Raises:
        ValueError: for an unknown method.
    """
    step_max = step_max_for(robot, n_joints)
    if method == "paper" or method in ("yip2014", "pmd"):  # the paper's ε, filter, step box
        cfg = paper_config(n_joints, step_max)
        return dataclasses.replace(cfg, period_s=period_s)
    if method in ("ddpmi", "oracle"):
        # Probing Ĵ(0) + stall re-probe, no informativeness gate (the gate stalled cm3 in its
        # tendon dead band, J0 x100 without probing deadlocked at joint limits); the step on
        # the lag-compensated error of a faster filter (the paper's Λ = 2 1/s lags 7 steps:
        # with a bounded step even the true Jacobian overshot and limit-cycled); Ĵ learns by
        # RLS (Broyden copied the pixel noise of a tip in contact into Ĵ and dithered) through
        # the drive's declared backlash. The oracle runs this loop with the true Jacobian (its
        # finite differences already see the drive as it is: no backlash declared).
        backlash = ROBOT_BACKLASH.get(robot) if method == "ddpmi" else None
        return ControllerConfig(
            beta=0.7,
            # the probe moves each joint back only where the drive has play (the cm3): the
            # EndoWrist's return moves measured nothing new (dev runs, 7 seeds x 8 scenes:
            # without them 6 of 8 medians fell by 10-25 %); the cm3 was slower without them
            j0=J0Config(
                mode="probe",
                probe_settle_calls=PROBE_SETTLE_CALLS if method == "ddpmi" else 2,
                probe_return=robot in ROBOT_BACKLASH,
                probe_move_calls=PROBE_MOVE_CALLS if method == "ddpmi" else 1,
            ),
            eps=1.0,
            filter_lambda=FILTER_LAMBDA if method == "ddpmi" else 2.0,
            period_s=period_s,
            step_max=step_max,
            min_update_step=min(step_max) * 1e-3,
            gate_fraction=0.0,
            stall_reprobe=True,
            stall_noise_ratio=STALL_NOISE_RATIO if method == "ddpmi" else 0.0,
            limit_margin=ROBOT_LIMIT_MARGIN.get(robot, 0.0) if method == "ddpmi" else 0.0,
            limit_weight_error_cap=method == "ddpmi",
            limit_margin_on_stall=LIMIT_MARGIN_ON_STALL if method == "ddpmi" else 0.0,
            lag_compensation=True,
            estimator="rls" if method == "ddpmi" else "broyden",
            rls_forgetting=RLS_FORGETTING,
            backlash=backlash if backlash and len(backlash) == n_joints else None,
            backlash_takeup=BACKLASH_TAKEUP if backlash and len(backlash) == n_joints else 0.0,
            backlash_chatter_steps=BACKLASH_CHATTER_STEPS if method == "ddpmi" else 0,
        )
    raise ValueError(f"unknown method {method!r}; one of {', '.join(METHODS)}")


def controller_factory(method: str) -> Callable[[Any, Any], Any] | None:
    """``fn(engine, goal) -> Controller`` for a baseline; None for the DD-PMI methods.

    ``oracle`` asks the simulator for the true Jacobian of the goal's feature every step;
    ``pmd`` uses :mod:`sim.nominal` with the simulator's true camera. Both raise ValueError
    without a simulator.
    """
    if method not in BASELINES:
        return None

    def build(engine: Any, goal: Any) -> Any:
        from app.control import baselines as bl

        parts, cfg, feature = engine.parts, engine.controller_config, goal.feature()
        n = len(parts.arm.joint_names)
        lim = parts.arm.joint_limits
        limits = (np.asarray(lim.lower, float), np.asarray(lim.upper, float))
        coupling = limits_coupling(lim)
        idx = list(parts.roles[goal.role])
        if method == "yip2014":
            ctrl = bl.YipCamarilloController(
                bl.yip_config_from(cfg), feature, n, limits, coupling=coupling
            )
        elif parts.world is None:
            raise ValueError(f"method {method!r} needs the simulator (--arm sim)")
        elif method == "oracle":
            world = parts.world

            def true_jacobian(_theta: np.ndarray) -> np.ndarray:
                fn = lambda pts: feature(pts[idx]).gamma  # noqa: E731
                return world.oracle_jacobian(fn, settle_s=ORACLE_SETTLE_S)

            ctrl = bl.oracle_controller(cfg, feature, n, true_jacobian, limits, coupling)
        else:
            from sim.nominal import nominal_model

            points = nominal_model(parts.world).points_fn(idx)
            ctrl = bl.pmd_controller(cfg, feature, n, points, limits, coupling=coupling)
        ctrl.set_goal(goal.gamma_d_array)
        return ctrl

    return build


def limits_coupling(limits: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """The arm's input coupling ``(A, b)`` of ``A θ <= b`` from its JointLimits, or None."""
    A = getattr(limits, "A", None)
    return None if A is None else (np.asarray(A, float), np.asarray(limits.b, float))


def config_to_dict(cfg: ControllerConfig) -> dict[str, Any]:
    """JSON-serialisable form of a controller configuration (stored with every recording)."""
    return dataclasses.asdict(cfg)


def config_from_dict(d: dict[str, Any]) -> ControllerConfig:
    """Inverse of :func:`config_to_dict` (tuples restored, so the result equals the original)."""
    d = dict(d)
    j0 = dict(d.pop("j0", {}))
    if j0.get("matrix") is not None:
        j0["matrix"] = tuple(tuple(float(x) for x in row) for row in j0["matrix"])
    if j0.get("probe_delta") is not None:
        j0["probe_delta"] = tuple(float(x) for x in j0["probe_delta"])
    for key in ("step_max", "step_min", "backlash"):
        if d.get(key) is not None:
            d[key] = tuple(float(x) for x in d[key])
    known = {f.name for f in dataclasses.fields(ControllerConfig)}
    unknown = set(d) - known
    if unknown:
        raise ValueError(f"unknown controller config keys: {sorted(unknown)}")
    return ControllerConfig(j0=J0Config(**j0), **d)


def tuple_of_floats(xs: Sequence[float]) -> tuple[float, ...]:
    """Plain floats (JSON-friendly) from any sequence of numbers."""
    return tuple(float(x) for x in xs)
