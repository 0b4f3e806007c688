"""The phase as a timeline lane: the recent phases side by side, beside the phase label.

Fed one ``(step, phase)`` per status tick from the snapshot; it keeps the last
:attr:`PhaseLane.steps` control steps and merges consecutive equal phases into segments, so
the lane shows e.g. learning -> converging -> contact -> converging -> converged as coloured
blocks proportional to their number of steps.
"""

from __future__ import annotations

import collections
import html

#: Phase -> colour (the status badge's).
PHASE_COLOURS = {
    "idle": "#868e96",
    "learning": "#f08c00",
    "converging": "#1c7ed6",
    "contact": "#e03131",
    "converged": "#2f9e44",
}

Segment = tuple[str, int]
"""A phase and how many control steps it lasted."""


class PhaseLane:
    """Recent phases per control step (see the module docstring)."""

    def __init__(self, steps: int = 450) -> None:
        self.steps = steps
        """Control steps shown (450: 30 s at 15 Hz)."""
        self._phases: collections.deque[tuple[int, str]] = collections.deque()

    def add(self, step: int, phase: str) -> None:
        """The phase at ``step``; steps between two ticks take the newer tick's phase, a step
        that did not advance changes nothing, a step back (a new session) starts over."""
        if self._phases and step < self._phases[-1][0]:
            self._phases.clear()
        if self._phases and step == self._phases[-1][0]:
            return
        self._phases.append((step, phase))
        while self._phases and self._phases[0][0] <= step - self.steps:
            self._phases.popleft()

    def clear(self) -> None:
        """Forget everything (a new session)."""
        self._phases.clear()

    def segments(self) -> tuple[Segment, ...]:
        """Consecutive phases as ``(phase, steps)``, oldest first."""
        out: list[list] = []
        prev = None
        for step, phase in self._phases:
            n = 1 if prev is None else step - prev
            prev = step
            if out and out[-1][0] == phase:
                out[-1][1] += n
            else:
                out.append([phase, n])
        return tuple((p, int(n)) for p, n in out)


def lane_html(segments: tuple[Segment, ...]) -> str:
    """The lane as a row of coloured blocks (``data-lane-phase`` on each, for tests)."""
    if not segments:
        return ""
    blocks = "".join(
        f'<span data-lane-phase="{html.escape(p)}" title="{html.escape(p)}: {n} steps" '
        f'style="flex:{n} 0 0;background:{PHASE_COLOURS.get(p, "#868e96")};min-width:2px"></span>'
        for p, n in segments
    )
    return (
        '<div data-phase-lane style="display:flex;height:9px;border-radius:3px;overflow:hidden;'
        f'margin:2px 0 4px 0;background:#e9ecef">{blocks}</div>'
    )
