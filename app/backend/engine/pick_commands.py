"""Feature points picked by the operator: check, hold if moving, hand them to the tracker.

Only a source that follows given points (the LK source: it has ``pick``) takes them; the
colour-marker tracker finds its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.context import EngineContext
from app.backend.engine.telemetry import EngineState, Phase
from app.backend.goals.goal import GoalError, goal_indices
from app.backend.session.picked_points import PointsError, check_points

S = EngineState


class PickRejected(ValueError):
    """The points cannot be taken (no LK tracker, malformed or outside the image)."""


def pickable(source: Any) -> bool:
    """True when ``source`` follows points it is given."""
    return callable(getattr(source, "pick", None))


def check_pick(ctx: EngineContext, cmd: c.PickPoints) -> None:
    """State-free checks of ``cmd``; raises :class:`PickRejected` saying what is wrong."""
    if not pickable(ctx.parts.source):
        raise PickRejected(
            f"this session's tracker ({ctx.parts.tracker}) finds its own points; "
            "pick points with --tracker lk"
        )
    try:
        check_points(cmd.points, tuple(ctx.parts.resolution))  # type: ignore[arg-type]
    except PointsError as exc:
        raise PickRejected(str(exc)) from None


def apply_pick(ctx: EngineContext, source_lock: Any, cmd: c.PickPoints) -> str:
    """Take the points (between two steps); stop autonomy first if it runs."""
    check_pick(ctx, cmd)
    s = ctx.session
    stopped = ""
    if ctx.machine.state in (S.RUNNING, S.PAUSED, S.CONVERGED):
        ctx.hold()
        ctx.machine.to(S.HOMED)
        s.controller = None
        s.phase = Phase.IDLE
        stopped = "; autonomy stopped (Start to continue)"
    parts = ctx.parts
    with source_lock:
        parts.source.pick(cmd.points)  # type: ignore[attr-defined]
        parts.marker_names = tuple(parts.source.names)  # type: ignore[attr-defined]
        parts.roles = dict(parts.source.roles)  # type: ignore[attr-defined]
    world = parts.world  # the simulator's truth follows the new picks (SimWorld.track_surface)
    if getattr(world, "tracks_surface", False) and len(cmd.points) == len(world.markers):
        world.track_surface(np.asarray(cmd.points, dtype=float))
    kept = ""
    if s.goal is not None:
        try:
            goal_indices(s.goal, parts.roles)
            kept = "; goal kept"
        except GoalError:
            s.goal = None
            s.waypoints.clear()
            kept = "; goal cleared (it needs other points)"
    n = len(cmd.points)
    msg = f"{n} feature point{'s' if n != 1 else ''} picked{stopped}{kept}"
    ctx.emit("tracking", msg, source=cmd.source, points=[list(p) for p in cmd.points])
    return msg
