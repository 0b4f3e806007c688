"""What the battery runs: the paper's experiments x methods x seeds, and the parameter studies.

Every run is one :class:`RunSpec`, a plain frozen record that crosses process (and Ray)
boundaries. Experiments follow the paper's Results (Fig. "summary": free space on both
robots, shape control, five obstructed environments, the heart, the deformable object);
here every scene runs on both robots, as the simulator allows.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from app.backend.session.presets import METHODS

#: The simulator's built-in scenes in the paper's order.
SCENES = (
    "free",
    "rigid_flat",
    "rigid_convex",
    "deformable_flat",
    "deformable_convex",
    "air_cushion",
    "heart_phantom",
    "deformable_object",
)
QUICK_SCENES = ("free", "rigid_flat")
#: Step budget of every ``--quick`` run (keeps the smoke test to a few minutes).
QUICK_MAX_STEPS = 600
#: Paper Fig. 16: Ĵ(0) = scale x ones, β = 0.7 (5 mm instrument, free space).
J0_SCALES = (1.0, 10.0, 100.0, 1000.0, 10000.0)
#: Paper Fig. 17: β with the best Ĵ(0) scale.
BETAS = (0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
#: Five radii of curvature for the shape study (cm3, free space), px at 320 x 240.
RADII_PX = (150.0, 200.0, 300.0, 450.0, 700.0)
#: Methods of the shape-radius study.
RADIUS_METHODS = ("paper", "ddpmi")


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One headless run of the battery."""

    group: str
    """``main``, ``j0``, ``beta``, ``radius``, ``candidates`` or ``rendered``."""
    experiment: str
    """Row label, e.g. ``endowrist5/rigid_flat`` or ``endowrist5/free shape``."""
    robot: str
    """``endowrist5`` or ``cm3``."""
    scene: str
    """Built-in scene name."""
    method: str
    """One of :data:`app.backend.session.presets.METHODS` (the base of a variant)."""
    seed: int
    """Seed: camera perturbation, pixel noise and the sampled target."""
    goal: str = "target"
    """``target`` (a reachable tip target sampled from the seed) or ``radius``."""
    radius_px: float | None = None
    """Radius goal, px; None with ``goal == "radius"``: sampled from the seed."""
    target_px: tuple[float, float] | None = None
    """Tip target, px; None: sampled from the seed in the run (``--target random``). The
    battery samples each (robot, scene, seed) once and fills this in for every method."""
    variant: str = ""
    """Label of a configuration change (``j0x100``, ``beta0.5``, a candidate name)."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """ControllerConfig changes: ``("beta", 0.5)``, ``("j0.scale", 100.0)``, ``("j0.mode", ...)``."""
    render: bool = False
    """Close the loop through the rendered camera and tracker (else ground truth + noise)."""
    tracker: str = "markers"
    """Rendered runs: ``markers`` (the banded instrument) or ``lk`` (Lucas-Kanade on the
    bare-metal instrument, started from the true points; its session draws the seed's target
    for the surface under them, :func:`app.bench.battery_exec.shares_goal`)."""
    max_steps: int = 1500
    """Control steps before the run counts as failed."""
    trace: bool = False
    """Keep the per-step trace and the first frame (for the figures)."""

    @property
    def label(self) -> str:
        """Method or variant name shown in tables."""
        return self.variant or self.method


def main_specs(
    robots, scenes, methods, seeds: int, *, max_steps: int = 1500, oracle_seeds: int | None = None
) -> list[RunSpec]:
    """Both robots x scenes x methods x seeds with sampled targets, plus cm3 shape control.

    The oracle (one finite-difference Jacobian per step, ~50x the cost of a step) runs on
    the first ``oracle_seeds`` seeds only (None: all).
    """

    def n_seeds(method: str) -> int:
        return min(seeds, oracle_seeds) if method == "oracle" and oracle_seeds else seeds

    out = []
    for robot in robots:
        for scene in scenes:
            for method in methods:
                for seed in range(n_seeds(method)):
                    out.append(
                        RunSpec(
                            "main",
                            f"{robot}/{scene}",
                            robot,
                            scene,
                            method,
                            seed,
                            max_steps=max_steps,
                            trace=seed == 0,
                        )
                    )
    if "cm3" in robots and "free" in scenes:
        for method in methods:
            for seed in range(n_seeds(method)):
                out.append(
                    RunSpec(
                        "main",
                        "cm3/free shape",
                        "cm3",
                        "free",
                        method,
                        seed,
                        goal="radius",
                        max_steps=max_steps,
                        trace=seed == 0,
                    )
                )
    return out


def j0_specs(seeds: int, *, max_steps: int = 1500) -> list[RunSpec]:
    """Paper Fig. 16: the paper's method with Ĵ(0) = scale x ones (endowrist5, free)."""
    return [
        RunSpec(
            "j0",
            "J0 scale",
            "endowrist5",
            "free",
            "paper",
            seed,
            variant=f"J0 x{s:g}",
            overrides=(("j0.scale", s),),
            max_steps=max_steps,
            trace=seed == 0,
        )
        for s in J0_SCALES
        for seed in range(seeds)
    ]


def beta_specs(best_scale: float, seeds: int, *, max_steps: int = 1500) -> list[RunSpec]:
    """Paper Fig. 17: β in :data:`BETAS` with Ĵ(0) = best_scale x ones."""
    return [
        RunSpec(
            "beta",
            "beta",
            "endowrist5",
            "free",
            "paper",
            seed,
            variant=f"beta {b:g}",
            overrides=(("j0.scale", best_scale), ("beta", b)),
            max_steps=max_steps,
            trace=seed == 0,
        )
        for b in BETAS
        for seed in range(seeds)
    ]


def radius_specs(seeds: int, *, max_steps: int = 1500) -> list[RunSpec]:
    """Five radii of curvature (cm3 shape control in free space)."""
    return [
        RunSpec(
            "radius",
            "radius",
            "cm3",
            "free",
            m,
            seed,
            goal="radius",
            radius_px=r,
            variant=f"{m} R{r:g}",
            max_steps=max_steps,
            trace=seed == 0,
        )
        for m in RADIUS_METHODS
        for r in RADII_PX
        for seed in range(seeds)
    ]


#: Candidate defaults for ``ddpmi``: name -> ControllerConfig fields set on top of the
#: ``ddpmi`` preset (each names every field it depends on, so it does not drift with the preset).
CANDIDATES: dict[str, tuple[tuple[str, Any], ...]] = {
    "no lag compensation": (
        ("j0.mode", "probe"),
        ("stall_reprobe", True),
        ("lag_compensation", False),
    ),
    "no backlash": (
        ("j0.mode", "probe"),
        ("stall_reprobe", True),
        ("lag_compensation", True),
        ("backlash", None),
    ),
    "probe settle 1": (
        ("j0.mode", "probe"),
        ("stall_reprobe", True),
        ("lag_compensation", True),
        ("j0.probe_settle_calls", 1),
    ),
    "stall window 30": (
        ("j0.mode", "probe"),
        ("stall_reprobe", True),
        ("lag_compensation", True),
        ("stall_window", 30),
    ),
    "damping 1": (
        ("j0.mode", "probe"),
        ("stall_reprobe", True),
        ("lag_compensation", True),
        ("damping", 1.0),
    ),
    "J0 x100+reprobe": (
        ("j0.mode", "scaled"),
        ("j0.scale", 100.0),
        ("stall_reprobe", True),
        ("lag_compensation", True),
    ),
}


def candidate_specs(robots, scenes, seeds: int, *, max_steps: int = 1500) -> list[RunSpec]:
    """Every candidate default for ``ddpmi`` on every robot and scene."""
    return [
        RunSpec(
            "candidates",
            f"{robot}/{scene}",
            robot,
            scene,
            "ddpmi",
            seed,
            variant=name,
            overrides=ov,
            max_steps=max_steps,
        )
        for name, ov in CANDIDATES.items()
        for robot in robots
        for scene in scenes
        for seed in range(seeds)
    ]


def rendered_specs(robots, seeds: int, *, max_steps: int = 1500) -> list[RunSpec]:
    """A rendered subset: free space and the rigid plate through the camera, with the
    colour-marker tracker and, beside it (variant ``<method>+lk``), LK on the bare-metal
    instrument."""
    return [
        RunSpec(
            "rendered",
            f"{robot}/{scene}",
            robot,
            scene,
            m,
            seed,
            variant="" if tracker == "markers" else f"{m}+lk",
            render=True,
            tracker=tracker,
            max_steps=max_steps,
        )
        for robot in robots
        for scene in ("free", "rigid_flat")
        for m in ("paper", "ddpmi")
        for tracker in ("markers", "lk")
        for seed in range(seeds)
    ]


def check_methods(methods) -> tuple[str, ...]:
    """Validate method names against :data:`METHODS`; raises ValueError naming the valid ones."""
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ValueError(f"unknown method(s) {bad}; one of {', '.join(METHODS)}")
    return tuple(methods)
