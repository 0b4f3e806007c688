"""The status panel's view of one engine snapshot, and its rendering as HTML.

The status tick (~10 Hz) takes one :class:`~app.backend.engine.snapshot.EngineSnapshot`,
builds one :class:`StatusView` from it and every client's panel shows it, so the engine is
read once per tick whatever the number of browsers.
"""

from __future__ import annotations

import html
import math
from typing import Any, NamedTuple

import numpy as np

from app.backend.engine.snapshot import EngineSnapshot
from app.backend.engine.telemetry import SessionEvent
from app.backend.goals.goal import Goal, GoalError, goal_indices
from app.backend.goals.shape_fit import fitted_arcs
from app.interfaces.features import FeatureSample
from app.ui.phase_lane import PHASE_COLOURS as LANE_COLOURS
from app.ui.phase_lane import Segment, lane_html

#: Phase -> badge colour (the paper's phases; idle is grey): the lane's colours.
PHASE_COLOURS = LANE_COLOURS

#: Engine state -> badge colour.
STATE_COLOURS = {
    "DISABLED": "#868e96",
    "ENABLED": "#1098ad",
    "HOMED": "#1c7ed6",
    "RUNNING": "#2f9e44",
    "PAUSED": "#f08c00",
    "CONVERGED": "#2f9e44",
    "FAULT": "#e03131",
}


class StatusView(NamedTuple):
    """What the status panel shows, read from the engine at one instant."""

    state: str
    """Engine state (mirrors the arm's CRTK state: DISABLED, ENABLED, HOMED ...)."""
    phase: str
    """Phase label (idle, learning, converging, contact, converged)."""
    mode: str
    """``autonomy``, ``teleop`` or ``idle``."""
    step: int
    """Control step of the newest record."""
    ede: float
    """Euclidean distance error, px (NaN without a goal)."""
    ymm: float
    """Yoshikawa manipulability of Ĵ (NaN without a controller)."""
    loop_hz: float
    """Measured control-loop rate, Hz."""
    t_s: float
    """Session time of the newest record, s."""
    goal: str
    """Goal description, or ``"none"``."""
    holder: str | None
    """The command source holding control."""
    estop: bool
    """E-stop latched (needs Enable)."""
    fault: str
    """Why the engine is in FAULT, or ``""``."""
    robot: str
    """Robot name."""
    scene: str
    """Scene name."""
    arm_kind: str
    """``sim`` or ``crtk``."""
    joint_names: tuple[str, ...]
    """Names of the controlled inputs."""
    theta: tuple[float, ...]
    """Measured controlled inputs (rad or m)."""
    camera: str = "sim"
    """Where frames come from (``sim``, ``ros:<topic>``, ``opencv:<spec>``)."""
    tracker: str = "markers"
    """``markers``, ``lk`` or ``none``."""
    points_lost: int = 0
    """Tracked points the tracker reports lost (or out of frame) in the newest sample."""
    unit: str = "px"
    """Unit of the EDE: the goal's (px, 1/kpx, mm, 1/px)."""
    path: str = ""
    """Path phase, time and tracking error (RMS and max), or ``""`` without a path."""
    shape: str = ""
    """Signed radii of the arcs fitted to the goal's body points, or ``""``."""
    feedback: str = "camera"
    """Feature source: ``camera``, or a 3-D sensor (``em``, ``fbg``)."""
    lane: tuple[Segment, ...] = ()
    """Recent phases as ``(phase, steps)`` (:class:`app.ui.phase_lane.PhaseLane`)."""


def _stats(t: dict[str, Any] | None, unit: str) -> str:
    if not t or not t["n"]:
        return ""
    return f"RMS {t['rms']:.2f} {unit}, max {t['max']:.2f} {unit}"


def path_text(snap: EngineSnapshot) -> str:
    """Phase, path time and tracking error, ``""`` without a path, e.g.
    ``"follow 3.2/15.0 s; tracked RMS 0.50 px, max 1.36 px; true tip RMS …"``.

    *tracked*: the error the controller sees (the tracker's tip); *true tip*: the
    simulator's (absent on hardware).
    """
    path = snap.path
    if path is None:
        return ""
    unit = path.units
    text = f"{snap.path_phase} {min(snap.path_t_s, path.duration_s):.1f}/{path.duration_s:.1f} s"
    measured, true = _stats(snap.tracking_measured, unit), _stats(snap.tracking, unit)
    for label, stats in (("tracked", measured), ("true tip", true)):
        if stats:
            text += f"; {label} {stats}"
    return text


def shape_text(goal: Goal | None, sample: FeatureSample | None, roles: dict) -> str:
    """Signed radii of the arcs fitted to the newest points of a shape goal, or ``""``."""
    if goal is None or goal.kind not in ("s_shape", "mixed") or sample is None:
        return ""
    pts = np.asarray(sample.points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        return ""
    try:
        arcs = fitted_arcs(goal.kind, pts[list(goal_indices(goal, roles))])
    except GoalError:
        return ""
    radii = [a["signed_radius_px"] for a in arcs]
    return ", ".join("straight" if r is None else f"R {r:+.0f} px" for r in radii)


def read_status(snap: EngineSnapshot) -> StatusView:
    """What the status panel shows, from one snapshot of the engine."""
    rec, goal = snap.latest, snap.goal
    nan = float("nan")
    return StatusView(
        state=snap.state.value,
        phase=snap.phase.value,
        mode=snap.mode if rec is None else rec.mode,
        step=0 if rec is None else int(rec.step),
        ede=nan if rec is None else float(rec.ede),
        ymm=nan if rec is None else float(rec.ymm),
        loop_hz=0.0 if rec is None else float(rec.loop_hz),
        t_s=0.0 if rec is None else float(rec.t_s),
        goal="none" if goal is None else goal.describe(),
        holder=snap.holder,
        estop=snap.estop,
        fault=snap.fault,
        robot=snap.robot,
        scene=snap.scene,
        arm_kind=snap.arm_kind,
        joint_names=snap.joint_names,
        theta=() if rec is None else tuple(float(x) for x in rec.theta),
        unit=snap.unit,
        path=path_text(snap),
        shape=shape_text(goal, snap.sample, snap.roles),
        feedback=snap.feedback,
        camera=snap.camera,
        tracker=snap.tracker,
        points_lost=_lost(snap.sample),
    )


def _lost(sample: Any) -> int:
    if sample is None:
        return 0
    return sum(getattr(x, "value", x) != "ok" for x in sample.status)


def _fmt(x: float, digits: int = 2) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def _badge(text: str, colour: str, big: bool = False) -> str:
    size = "1.05em" if big else "0.85em"
    return (
        f'<span style="background:{colour};color:white;border-radius:4px;'
        f'padding:1px 7px;font-weight:600;font-size:{size}">{html.escape(text)}</span>'
    )


def status_html(s: StatusView, role: str) -> str:
    """The live status block: phase with its colour, state, numbers, role line."""
    phase = _badge(s.phase.upper(), PHASE_COLOURS.get(s.phase, "#868e96"), big=True)
    state = _badge(s.state, STATE_COLOURS.get(s.state, "#868e96"))
    rows = [
        ("step", str(s.step)),
        ("EDE", f"{_fmt(s.ede)} {s.unit}"),
        ("YMM", _fmt(s.ymm, 4)),
        ("loop", f"{_fmt(s.loop_hz, 1)} Hz"),
        ("mode", s.mode),
        ("goal", s.goal),
        *((("fit", s.shape),) if s.shape else ()),
        *((("path", s.path),) if s.path else ()),
        ("arm", f"{s.arm_kind}: {s.robot} / {s.scene}"),
        *((("feedback", s.feedback),) if s.feedback != "camera" else ()),
        ("camera", f"{s.camera} · tracker {s.tracker}"),
        *(
            (("lost", f"{s.points_lost} point(s) lost: the loop holds; re-pick them"),)
            if s.points_lost
            else ()
        ),
    ]
    if s.theta:
        joints = ", ".join(
            f"{html.escape(n)} {x:+.4f}" for n, x in zip(s.joint_names, s.theta, strict=False)
        )
        rows.append(("θ", joints))
    table = "".join(
        f'<tr><td style="color:#868e96;padding-right:8px">{k}</td>'
        f'<td data-status="{k}">{html.escape(str(v))}</td></tr>'  # a field may be None mid-switch
        for k, v in rows
    )
    alert = ""
    if s.estop:
        alert = f'<div style="color:#e03131;font-weight:700">E-STOP latched: {html.escape(s.fault or "holding")}; Enable to continue</div>'  # noqa: E501
    elif s.fault:
        alert = f'<div style="color:#e03131;font-weight:700">FAULT: {html.escape(s.fault)}</div>'
    return (
        f'<div style="font-size:0.9em" data-phase="{s.phase}" data-state="{s.state}">'
        f'<div style="margin-bottom:4px">{phase} {state}</div>{lane_html(s.lane)}{alert}'
        f"<table>{table}</table>"
        f'<div style="margin-top:4px;color:#495057" data-role>{html.escape(role)}</div></div>'
    )


_LEVEL_COLOURS = {"error": "#e03131", "warning": "#f08c00", "info": "#495057"}


def events_html(events: list[SessionEvent]) -> str:
    """The event log, newest first."""
    if not events:
        return '<div style="font-size:0.8em;color:#868e96">no events yet</div>'
    lines = []
    for ev in reversed(events):
        colour = _LEVEL_COLOURS.get(ev.level, "#495057")
        lines.append(
            f'<div style="color:{colour}">'
            f'<span style="color:#868e96">#{ev.step} {html.escape(ev.kind)}</span> '
            f"{html.escape(ev.message)}</div>"
        )
    return f'<div style="font-size:0.8em;line-height:1.3" data-events>{"".join(lines)}</div>'


def role_text(source: str, holder: str | None) -> str:
    """What a client is told about its role."""
    if holder == source:
        return "You have control."
    if holder is None:
        return "Nobody has control: take it to command the robot."
    return f"Read-only: {holder} has control. E-STOP still works; take control to command."
