"""``ddpmi run`` goal options other than a tip target or a radius: ``--shape s|mixed``, ``--feedback em|fbg``, ``--path``.

:func:`option_goal_command` turns those options into one engine command (None when only the
classic ``--target`` / ``--radius`` are used, which :mod:`app.backend.session.headless` handles as
before); :func:`option_goal_result` adds the matching keys to the ``--json`` result. Random goals
are sampled from the seed, reachable by construction (:mod:`sim.reachable`).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from app.backend.engine import commands as c
from app.backend.goals.paths import PathError, TargetPath, circle_path, load_path

SOURCE = "cli"
#: ``--path circle``: radius px and period s of the circle (at 320 px image width).
CIRCLE_DEFAULT = (10.0, 15.0)


class GoalOptionError(ValueError):
    """Options that do not make one goal (``ddpmi run`` exits 2 with this message)."""


def _numbers(text: str, n: int, what: str, *, inf: bool = False) -> tuple[float, ...]:
    try:
        xs = tuple(float(p) for p in text.split(","))
    except ValueError:
        xs = ()
    if len(xs) != n or not all(math.isfinite(x) or (inf and math.isinf(x)) for x in xs):
        raise GoalOptionError(f"{what}, got {text!r}")
    return xs


def _is_random(text: str | None) -> bool:
    return text is not None and text.strip().lower() == "random"


def _need_world(engine, what: str):
    if engine.parts.world is None:
        raise GoalOptionError(f"{what} needs the simulator (--arm sim) to know what is reachable")
    return engine.parts.world


def circle_around_reachable(engine, rng: np.random.Generator, spec: str) -> TargetPath:
    """``circle`` or ``circle:R,T``: one turn of R px in T s around an interior tip pixel.

    The centre is the tip bent twice the home bend (:func:`sim.reachable.interior_tip`),
    inside the workspace, so a small circle around it is reachable; the start angle is drawn
    from ``rng``.
    """
    from sim.reachable import interior_tip

    world = _need_world(engine, "--path circle")
    radius, period = CIRCLE_DEFAULT
    if spec != "circle":
        radius, period = _numbers(
            spec.removeprefix("circle:"), 2, "--path circle:R,T needs R px, T s"
        )
    scale = engine.parts.resolution[0] / 320.0
    center = interior_tip(world)
    return circle_path(
        center,
        radius * scale,
        period,
        samples_per_turn=max(16, int(4 * period)),
        start_angle_rad=float(rng.uniform(0.0, 2.0 * math.pi)),
    )


def _path_command(cfg, engine, rng) -> c.SetPath:
    if cfg.target is not None or cfg.radius is not None or cfg.radii is not None:
        raise GoalOptionError("--path is a goal of its own: drop --target, --radius and --radii")
    spec = cfg.path.strip()
    try:
        if spec == "circle" or spec.startswith("circle:"):
            path = circle_around_reachable(engine, rng, spec)
        else:
            path = load_path(pathlib.Path(spec))
    except PathError as exc:
        raise GoalOptionError(str(exc)) from None
    rows = tuple(tuple(r) for r in path.as_rows())
    return c.SetPath(points=rows, dynamic=cfg.dynamic, source=SOURCE)


def _sensor_command(cfg, engine, rng) -> c.SetSensorTarget:
    if cfg.method not in ("paper", "ddpmi"):
        raise GoalOptionError(
            f"--method {cfg.method} works on image points; with --feedback {cfg.feedback}"
            " use --method paper or ddpmi"
        )
    if cfg.radius is not None or cfg.radii is not None or cfg.shape != "c":
        raise GoalOptionError(
            f"--feedback {cfg.feedback} takes a 3-D point goal: --target X,Y,Z (mm) or random"
        )
    if cfg.target is None:
        raise GoalOptionError(f"--feedback {cfg.feedback} needs --target X,Y,Z (mm) or random")
    if _is_random(cfg.target):
        from sim.reachable import sample_sensor_point

        world = _need_world(engine, "--target random")
        x, y, z = sample_sensor_point(world, engine.parts.source.sensor, rng)
    else:
        x, y, z = _numbers(cfg.target, 3, "--target must be X,Y,Z in mm (sensor frame) or random")
    return c.SetSensorTarget(x=float(x), y=float(y), z=float(z), eps=cfg.eps, source=SOURCE)


def _s_shape_command(cfg, engine, rng) -> c.SetShape:
    if cfg.target is not None or cfg.radius is not None:
        raise GoalOptionError("--shape s takes --radii R1,R2 (px) only")
    if cfg.radii is None:
        raise GoalOptionError("--shape s needs --radii R1,R2 (signed px) or --radii random")
    if _is_random(cfg.radii):
        from sim.reachable import sample_s_shape

        r1, r2 = sample_s_shape(_need_world(engine, "--radii random"), rng)
    else:
        r1, r2 = _numbers(
            cfg.radii, 2, "--radii must be R1,R2 in px (signed, inf: straight) or random", inf=True
        )
    return c.SetShape(radii=(float(r1), float(r2)), eps=cfg.eps, source=SOURCE)


def _mixed_command(cfg, engine, rng) -> c.SetMixed:
    if cfg.radii is not None:
        raise GoalOptionError("--shape mixed takes --target U,V and --radius R (not --radii)")
    if _is_random(cfg.target) and cfg.radius is None:
        from sim.reachable import sample_mixed

        u, v, radius = sample_mixed(_need_world(engine, "--target random"), rng)
    elif cfg.target is None or cfg.radius is None or _is_random(cfg.target):
        raise GoalOptionError(
            "--shape mixed needs --target U,V and --radius R (px), or --target random alone"
        )
    else:
        u, v = _numbers(cfg.target, 2, "--target must be U,V in px or 'random'")
        radius = float(cfg.radius)
    return c.SetMixed(
        u=float(u),
        v=float(v),
        radius_px=float(radius),
        curvature_weight=cfg.curvature_weight,
        source=SOURCE,
    )


def option_goal_command(cfg, engine) -> c.Command | None:
    """The goal command for ``--path``, ``--feedback em|fbg`` or ``--shape s|mixed``.

    Returns:
        None for the classic options (``--target`` or ``--radius`` alone, camera feedback).

    Raises:
        GoalOptionError: options that do not make exactly one goal.
    """
    rng = np.random.default_rng([cfg.seed, 11])
    if cfg.path is not None:
        return _path_command(cfg, engine, rng)
    if cfg.feedback != "camera":
        return _sensor_command(cfg, engine, rng)
    if cfg.shape == "s":
        return _s_shape_command(cfg, engine, rng)
    if cfg.shape == "mixed" or (cfg.target is not None and cfg.radius is not None):
        return _mixed_command(cfg, engine, rng)  # `--target U,V --radius R`: tip and bend at once
    if cfg.radii is not None:
        raise GoalOptionError("--radii needs --shape s")
    return None


def option_goal_result(cfg, engine) -> dict[str, Any]:
    """Extra ``--json`` keys: goal kind, EDE unit, feedback, and the path's tracking error."""
    goal = engine.goal
    path = engine.path_dict()
    if path is not None:
        path = {k: v for k, v in path.items() if k != "points"}
    return {
        "goal_kind": None if goal is None else goal.kind,
        "ede_unit": "px" if goal is None else goal.unit,
        "feedback": cfg.feedback,
        "path": path,
    }
