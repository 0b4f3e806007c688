"""A JSON-friendly view of the engine's state (``GET /api/state``, the WebSocket stream, the GUI)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _num(x: Any) -> float | None:
    """A float, or None for NaN/inf (JSON has neither)."""
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _arr(a: Any) -> Any:
    """Nested lists with NaN/inf as None."""
    if a is None:
        return None
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 0:
        return _num(arr)
    return [_arr(x) for x in arr]


def event_dict(ev: Any) -> dict[str, Any]:
    """One :class:`SessionEvent` as a dict."""
    return {
        "step": ev.step,
        "t_s": _num(ev.t_s),
        "kind": ev.kind,
        "level": ev.level,
        "message": ev.message,
    }


def state_dict(engine: Any, *, events: int = 20) -> dict[str, Any]:
    """Everything an operator view needs, from the latest step record and the engine."""
    rec = engine.latest
    parts = engine.parts
    goal = engine.goal
    out: dict[str, Any] = {
        "state": engine.state.value,
        "mode": engine.mode,
        "phase": engine.phase.value,
        "estop": engine.estopped,
        "fault": engine.fault_reason or None,
        "control_holder": engine.arbiter.holder,
        "robot": parts.robot,
        "scene": parts.scene,
        "seed": parts.seed,
        "arm": parts.arm_kind,
        "method": engine.config.method,
        "joint_names": list(parts.arm.joint_names),
        "marker_names": list(parts.marker_names),
        "resolution": list(parts.resolution),
        "goal": None
        if goal is None
        else {
            "kind": goal.kind,
            "gamma_d": list(goal.gamma_d),
            "role": goal.role,
            "eps": goal.eps,
            "weights": None if goal.weights is None else list(goal.weights),
            "unit": goal.unit,
        },
        "target": list(goal.gamma_d) if goal is not None and goal.kind == "target" else None,
        "waypoints": [list(w.gamma_d) for w in engine.waypoints],
        "nogo": [list(r) for r in engine.nogo],
        "eps_px": _num(engine.controller_config.eps),
        "events": [event_dict(e) for e in engine.recent_events(events)],
        **beyond_fields(engine),
    }
    if rec is None:
        out.update(step=0, ede=None, ymm=None, jacobian=None, theta=None, loop_hz=None)
        return out
    out.update(
        step=rec.step,
        t_s=_num(rec.t_s),
        ede=_num(rec.ede),
        ymm=_num(rec.ymm),
        jacobian=_arr(rec.jacobian),
        theta=_arr(rec.theta),
        theta_cmd=_arr(rec.theta_cmd),
        dtheta=_arr(rec.dtheta),
        points=_arr(rec.points),
        points_valid=[bool(v) for v in rec.points_valid],
        gamma=_arr(rec.gamma),
        gamma_d=_arr(rec.gamma_d),
        controller_status=rec.controller_status,
        loop_hz=_num(rec.loop_hz),
        contact_true=rec.contact_true,
        shape_fit=_shape_fit(engine, rec),
    )
    return out


def beyond_fields(engine: Any) -> dict[str, Any]:
    """Feedback kind and unit, and the path (with its tracking error), for every snapshot."""
    source = engine.parts.source
    path_dict = getattr(engine, "path_dict", None)
    return {
        "feedback": getattr(source, "kind", "camera"),
        "point_dim": int(getattr(source, "point_dim", 2)),
        "point_unit": getattr(source, "units", "px"),
        "path": path_dict() if path_dict is not None else None,
        "shape_fit": [],
    }


def _shape_fit(engine: Any, rec: Any) -> list[dict[str, Any]]:
    """Arcs fitted to the goal's points of the latest record (empty for other goals)."""
    from app.backend.goals.goal import GoalError, goal_indices
    from app.backend.goals.shape_fit import fitted_arcs

    goal = engine.goal
    if goal is None or goal.point_dim != 2 or np.shape(rec.points)[-1] != 2:
        return []
    try:
        idx = list(goal_indices(goal, engine.parts.roles))
    except GoalError:
        return []
    return fitted_arcs(goal.kind, np.asarray(rec.points, dtype=float)[idx])
