"""What a click on the camera image means, per click mode (pure logic, no GUI).

* ``target``: the clicked pixel becomes the tip's target (``SetTarget``).
* ``waypoints``: clicks collect a draft list; *Send waypoints* submits ``SetWaypoints``.
* ``no-go``: two clicks give the opposite corners of a rectangle; it is added to the
  engine's current regions and sent as ``SetNoGo``.
* ``mixed``: the click is the tip target of a mixed goal ("tip here, with this bend"); the
  *Mixed* form's *Apply* sends it with the radius and the weight (``SetMixed``).
* ``path``: clicks add vertices to a path draft (:class:`app.ui.path_draft.PathDraft`);
  *Send path* submits ``SetPath``.
* ``points``: clicks pick the feature points for the LK tracker, base to tip (1 for a
  target, 3 for curvature, 5 for an S-shape); *Track picked points* submits ``PickPoints``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

from app.backend.engine import commands as c
from app.ui.path_draft import PathDraft
from app.ui.pixel import PixelHit

ClickMode = Literal["target", "waypoints", "no-go", "mixed", "path", "points"]
CLICK_MODES: tuple[ClickMode, ...] = ("target", "waypoints", "no-go", "mixed", "path", "points")

#: Most feature points one pick may hold (the engine's limit).
MAX_PICKS = 8

#: Most waypoints one draft may hold (the API accepts up to 1000; a GUI list stays short).
MAX_WAYPOINTS = 50
#: Most no-go rectangles (the API's limit).
MAX_NOGO = 32


class ClickOutcome(NamedTuple):
    """What to do after a click."""

    command: c.Command | None
    """A command to submit, or None."""
    notice: str | None
    """A message for the operator (why nothing happened, what is pending), or None."""


@dataclasses.dataclass
class ClickTool:
    """One client's click mode and its draft state."""

    source: str
    """Command source of the client, ``gui:<id>``."""
    mode: ClickMode = "target"
    """What the next click does."""
    waypoints: list[tuple[float, float]] = dataclasses.field(default_factory=list)
    """Draft waypoint list, px."""
    corner: tuple[float, float] | None = None
    """First corner of a no-go rectangle being drawn, px."""
    mixed_tip: tuple[float, float] | None = None
    """Tip target of the mixed goal being set, px (None: not clicked yet)."""
    path: PathDraft = dataclasses.field(default_factory=PathDraft)
    """The path being drawn."""
    picks: list[tuple[float, float]] = dataclasses.field(default_factory=list)
    """Feature points picked and not sent yet, px, base to tip."""

    def set_mode(self, mode: str) -> None:
        """Switch mode; an unfinished rectangle is dropped, a waypoint draft is kept."""
        if mode not in CLICK_MODES:
            raise ValueError(f"click mode must be one of {CLICK_MODES}, got {mode!r}")
        self.mode = mode  # type: ignore[assignment]
        self.corner = None

    def draft(self) -> tuple[tuple[float, float], ...]:
        """Marks to draw: the waypoint draft, the first no-go corner, the mixed tip or the
        path draft (image paths only)."""
        if self.mode == "waypoints":
            return tuple(self.waypoints)
        if self.mode == "no-go" and self.corner is not None:
            return (self.corner,)
        if self.mode == "mixed" and self.mixed_tip is not None:
            return (self.mixed_tip,)
        if self.mode == "points":
            return tuple(self.picks)
        if self.mode == "path" and self.path.units == "px":
            return tuple((p[0], p[1]) for p in self.path.points)
        return ()

    def click(self, hit: PixelHit | None, nogo: tuple[tuple[float, ...], ...]) -> ClickOutcome:
        """Handle one click.

        Args:
            hit: where the ray met the image plane (None: it missed the plane).
            nogo: the engine's current no-go rectangles (a new one is added to them).
        """
        if hit is None or not hit.inside:
            where = "" if hit is None else f" (at {hit.u:.1f}, {hit.v:.1f} px)"
            return ClickOutcome(None, f"Click inside the camera image{where}: nothing was sent.")
        p = (hit.u, hit.v)
        if self.mode == "target":
            return ClickOutcome(c.SetTarget(u=hit.u, v=hit.v, source=self.source), None)
        if self.mode == "mixed":
            self.mixed_tip = p
            return ClickOutcome(
                None,
                f"Mixed goal tip at ({hit.u:.1f}, {hit.v:.1f}) px: set the"
                " radius and weight, then Apply mixed goal.",
            )
        if self.mode == "path":
            try:
                return ClickOutcome(None, self.path.add(hit.u, hit.v))
            except ValueError as exc:
                return ClickOutcome(None, str(exc))
        if self.mode == "points":
            if len(self.picks) >= MAX_PICKS:
                return ClickOutcome(None, f"At most {MAX_PICKS} points: track or clear them.")
            self.picks.append(p)
            return ClickOutcome(
                None,
                f"Point {len(self.picks)} at ({hit.u:.1f}, {hit.v:.1f}) px: pick base to tip "
                "(the last is the tip), then Track picked points.",
            )
        if self.mode == "waypoints":
            if len(self.waypoints) >= MAX_WAYPOINTS:
                return ClickOutcome(None, f"At most {MAX_WAYPOINTS} waypoints: send or clear them.")
            self.waypoints.append(p)
            return ClickOutcome(
                None,
                f"Waypoint {len(self.waypoints)} at ({hit.u:.1f}, {hit.v:.1f}) px: "
                "click more, then Send waypoints.",
            )
        if self.corner is None:
            self.corner = p
            return ClickOutcome(None, "First corner set: click the opposite corner.")
        (u0, v0), self.corner = self.corner, None
        rect = (min(u0, p[0]), min(v0, p[1]), max(u0, p[0]), max(v0, p[1]))
        if rect[2] - rect[0] < 1.0 or rect[3] - rect[1] < 1.0:
            return ClickOutcome(None, "The rectangle is under 1 px wide or high: draw it again.")
        if len(nogo) >= MAX_NOGO:
            return ClickOutcome(None, f"At most {MAX_NOGO} no-go regions: clear some first.")
        rects = tuple(tuple(float(x) for x in r) for r in nogo) + (rect,)
        return ClickOutcome(c.SetNoGo(rects=rects, source=self.source), None)  # type: ignore[arg-type]

    def send_waypoints(self) -> ClickOutcome:
        """The ``SetWaypoints`` command of the draft (the draft is kept until it is accepted)."""
        if not self.waypoints:
            return ClickOutcome(
                None, "No waypoints yet: choose the waypoints mode and click the image."
            )
        return ClickOutcome(c.SetWaypoints(points=tuple(self.waypoints), source=self.source), None)

    def send_picks(self) -> ClickOutcome:
        """The ``PickPoints`` command of the picked points (kept until it is accepted)."""
        if not self.picks:
            return ClickOutcome(
                None, "No points picked: choose the points mode and click the instrument."
            )
        return ClickOutcome(c.PickPoints(points=tuple(self.picks), source=self.source), None)
