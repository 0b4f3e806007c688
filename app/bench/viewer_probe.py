"""The Rerun web viewer in headless Chromium, watched: what it shows, its frame rate, the
bytes it received (for ``ddpmi bench rerun``)."""

from __future__ import annotations

import base64
from typing import Any

from app.bench.viewer_state import ViewerState, parse_viewer_state

#: Counts the viewer's animation frames (egui repaints through requestAnimationFrame).
_INIT_SCRIPT = """
(() => {
  window.__ddpmiFrames = 0;
  const raf = window.requestAnimationFrame.bind(window);
  window.requestAnimationFrame = (cb) => raf((t) => { window.__ddpmiFrames += 1; cb(t); });
})();
"""

_READ_STATE = """() => {
  const h = window._handle;
  if (!h) return null;
  const b = h.viewer_state();
  let s = '';
  for (let i = 0; i < b.length; i += 0x8000) s += String.fromCharCode(...b.subarray(i, i + 0x8000));
  return btoa(s);
}"""


class ViewerPage:
    """One viewer page: the state it shows, its repaints and the bytes it received."""

    def __init__(self, browser: Any, url: str, viewport: dict[str, int]) -> None:
        """Open ``url`` (the console's viewer URL) in a new context; returns before it loads."""
        ctx = browser.new_context(viewport=viewport)
        ctx.add_init_script(_INIT_SCRIPT)
        self.page = ctx.new_page()
        self.bytes_received = 0
        """Bytes the page received over the network since it opened (CDP ``dataReceived``)."""
        cdp = ctx.new_cdp_session(self.page)
        cdp.on("Network.dataReceived", self._on_data)
        cdp.send("Network.enable")
        self._cdp = cdp
        self.page.goto(url)

    def _on_data(self, ev: dict[str, Any]) -> None:
        self.bytes_received += int(ev.get("encodedDataLength") or ev.get("dataLength") or 0)

    def wait_started(self, timeout_s: float) -> None:
        """Until the viewer's app has started (``window._handle`` set).

        Raises:
            playwright.sync_api.TimeoutError: it did not within ``timeout_s``.
        """
        self.page.wait_for_function(
            "() => window._handle !== undefined", timeout=timeout_s * 1e3, polling=200
        )

    def state(self) -> ViewerState | None:
        """What the viewer shows now (None before it started)."""
        raw = self.page.evaluate(_READ_STATE)
        return None if raw is None else parse_viewer_state(base64.b64decode(raw))

    def frames(self) -> int:
        """Animation frames the viewer has drawn since the page opened."""
        return int(self.page.evaluate("() => window.__ddpmiFrames"))

    def screenshot(self, path: str) -> None:
        """Save what the page shows (PNG)."""
        self.page.screenshot(path=path)

    def pump(self, seconds: float) -> None:
        """Let the browser run for ``seconds`` (CDP events are delivered meanwhile)."""
        self.page.wait_for_timeout(seconds * 1e3)
