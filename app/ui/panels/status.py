"""Live status, the rolling EDE and YMM plots, the event log and the Rerun link."""

from __future__ import annotations

import html

import numpy as np
import viser
import viser.uplot as vu

from app.backend.engine.telemetry import SessionEvent
from app.ui.status_view import StatusView, events_html, role_text, status_html


def _plot(
    gui: viser.GuiApi, label: str, colour: str, title: str, y_axis_px: int = 50
) -> viser.GuiUplotHandle:
    """A rolling plot; ``y_axis_px`` is the width of the value axis (uPlot cuts longer labels)."""
    z = np.zeros(1)
    return gui.add_uplot(
        data=(z, z),
        series=(vu.Series(label="t (s)"), vu.Series(label=label, stroke=colour, width=2)),
        scales={"x": vu.Scale(time=False, auto=True), "y": vu.Scale(auto=True)},
        axes=(vu.Axis(scale="x"), vu.Axis(scale="y", size=y_axis_px)),
        title=title,
        aspect=2.0,
    )


def finite_xy(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples of ``y`` that are finite (uPlot's autoscale breaks on NaN)."""
    ok = np.isfinite(t) & np.isfinite(y)
    if not np.any(ok):
        z = np.zeros(1)
        return z, z
    return np.ascontiguousarray(t[ok]), np.ascontiguousarray(y[ok])


class StatusPanel:
    """Handles of one browser's status block, plots and event log."""

    def __init__(self, gui: viser.GuiApi, rerun_url: str | None, rerun_note: str) -> None:
        self.status = gui.add_html("<div>connecting to the session…</div>")
        self.ede_plot = _plot(gui, "EDE", "#1c7ed6", "EDE ‖Γ − Γd‖ (px)")
        # YMM reaches 1e8 on the cm3 (Ĵ in px/m): room for "100,000,000"
        self.ymm_plot = _plot(gui, "YMM", "#f08c00", "YMM √det(ĴĴᵀ)", y_axis_px=84)
        with gui.add_folder("Event log"):
            self.events = gui.add_html(events_html([]))
        if rerun_url:
            gui.add_html(
                f'<div style="font-size:0.85em">Rerun viewer: <a href="{html.escape(rerun_url)}" '
                f'target="_blank" rel="noopener" data-rerun>{html.escape(rerun_url)}</a></div>'
            )
        else:
            gui.add_html(
                f'<div style="font-size:0.85em;color:#868e96">Rerun viewer: {html.escape(rerun_note)}</div>'
            )
        self._unit = "px"
        self._last_status = ""
        self._last_events: tuple[int, ...] = ()
        self.plot_updates = 0

    def show_status(self, view: StatusView, source: str, prefix: str = "") -> None:
        """Update the status block (only when its text changed)."""
        if view.unit != self._unit:  # the EDE's unit follows the goal (px, 1/kpx, mm)
            self._unit = view.unit
            self.ede_plot.title = f"EDE ‖Γ − Γd‖ ({view.unit})"
        text = prefix + status_html(view, role_text(source, view.holder))
        if text != self._last_status:
            self._last_status = text
            self.status.content = text

    def show_plots(self, t: np.ndarray, ede: np.ndarray, ymm: np.ndarray) -> None:
        """Replace the plot data (rolling window or replay up to the cursor)."""
        self.ede_plot.data = finite_xy(t, ede)
        self.ymm_plot.data = finite_xy(t, ymm)
        self.plot_updates += 1

    def show_events(self, events: list[SessionEvent]) -> None:
        """Update the event log (only when new events arrived)."""
        key = tuple(id(e) for e in events)
        if key != self._last_events:
            self._last_events = key
            self.events.content = events_html(events)
