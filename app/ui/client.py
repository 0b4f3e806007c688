"""One connected browser: its command source, role, click tool, panels and notices.

Callbacks only validate and submit: :meth:`ClientSession.submit` hands the command to the
engine's queue and reports a refusal (or, when asked, the success) as a notification to
this browser. Nothing here touches the arm.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import viser

from app.backend.engine import commands as c
from app.ui.clicks import ClickTool

log = logging.getLogger(__name__)

#: Mantine colour of a notification per level.
LEVEL_COLOURS = {"error": "red", "warning": "yellow", "info": "blue", "ok": "green"}


def source_of(client_id: int) -> str:
    """The command source of a browser: ``gui:<client id>``."""
    return f"gui:{client_id}"


class ClientSession:
    """Per-browser state; the panels register their command controls here."""

    def __init__(self, console: Any, client: viser.ClientHandle) -> None:
        self.console = console
        self.client = client
        self.source = source_of(client.client_id)
        self.tool = ClickTool(self.source)
        self.controls: list[Any] = []
        self.operator: bool | None = None
        self.replay: Any = None
        self.panel: Any = None
        self.close_replay: Callable[[], None] | None = None
        self.view = "camera"
        self.view_pose: tuple = ()
        self.view_aspect = 0.0
        self.refreshers: list[Callable[[Any], None]] = []
        """Called with the status view on every status tick (GUI thread)."""
        self.after_click: list[Callable[[], None]] = []
        """Called after each image click was handled by :attr:`tool` (panels show drafts)."""
        self._last_click = 0.0
        self._rapid_warned = 0.0
        self.rapid_notices = 0

    # ------------------------------------------------------------------ feedback
    def notify(
        self, title: str, body: str, level: str = "info", seconds: float | None = 5.0
    ) -> None:
        """A notification in this browser only."""
        try:
            self.client.add_notification(
                title,
                body,
                color=LEVEL_COLOURS.get(level, "blue"),
                auto_close_seconds=seconds,
                with_close_button=True,
            )
        except Exception as exc:  # noqa: BLE001 - the browser may have gone
            log.debug("notification to %s failed: %s", self.source, exc)

    def submit(
        self, cmd: c.Command, *, ok: str | None = None, on_ok: Callable[[], None] | None = None
    ) -> None:
        """Queue ``cmd``; a refusal comes back to this browser as a red notification.

        Args:
            cmd: the command (its ``source`` must be this client's).
            ok: notification text on success (None: silent).
            on_ok: called (in the engine's thread) once the command was applied.
        """
        name = type(cmd).__name__

        def done(fut: Any) -> None:
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001
                self.notify(f"{name} failed", f"{type(exc).__name__}: {exc}", "error", 8)
                return
            if not res.ok:
                title = "Read-only" if res.code == "denied" else f"{name} refused"
                self.notify(title, res.message, "error" if res.code != "denied" else "warning", 8)
                return
            if on_ok is not None:
                on_ok()
            if ok:
                self.notify(name, ok if ok != "=" else res.message, "ok", 3)

        self.console.engine.submit(cmd).add_done_callback(done)

    def rapid_click(self) -> bool:
        """True (and a notice, at most once a second) when clicks come too fast."""
        now = time.monotonic()
        rapid = now - self._last_click < self.console.gui.rapid_click_s
        self._last_click = now
        if rapid and now - self._rapid_warned > 1.0:
            self._rapid_warned = now
            self.rapid_notices += 1
            self.notify(
                "Rapid clicks",
                "Clicks are arriving faster than the robot can follow: "
                "each one is handled in order and the newest target counts.",
                "warning",
                6,
            )
        return rapid

    # ------------------------------------------------------------------ role
    def register(self, *handles: Any) -> None:
        """Controls that only the operator may use (disabled while read-only)."""
        # viser 1.1.1 button groups cannot be disabled: they stay clickable and the engine's
        # arbiter refuses what a read-only browser sends (with a notice).
        handles = tuple(h for h in handles if not isinstance(h, viser.GuiButtonGroupHandle))
        self.controls.extend(handles)
        if self.operator is False:
            for h in handles:
                h.disabled = True

    def set_operator(self, operator: bool) -> bool:
        """Enable or disable the command controls; True when the role changed."""
        if operator == self.operator:
            return False
        self.operator = operator
        for h in self.controls:
            try:
                h.disabled = not operator
            except Exception:  # noqa: BLE001 - a removed handle
                pass
        return True
