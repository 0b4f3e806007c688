"""``ddpmi bench gui``: click-to-command latency and the image rate reaching a browser.

A real console (real-time simulator, viser GUI, API; no recorder) is driven by headless
Debian Chromium through Playwright:

* ``click_to_command_ms``: from the browser's ``pointerup`` on the camera image
  (``performance.timeOrigin + event.timeStamp``, wall clock) to the moment the engine's
  ``submit`` receives the resulting ``SetTarget`` (``time.time()`` in the console, same
  machine, same clock). Clicks are spaced so that viser's client-side throttle never merges
  two. ``click_to_applied_ms`` adds the wait for the control loop to apply it (up to one
  control period).
* ``image_hz``: camera images decoded by the browser per second (JPEG blobs whose texture
  load finished, counted by wrapping ``URL.createObjectURL``/``revokeObjectURL``) while the
  robot moves (a still view sends no images: viser skips identical bytes) and the server
  pushes the 25 Hz camera; ``server_image_hz`` is what the server actually sent,
  ``camera_hz`` the camera samples the engine produced, ``encoded_hz`` the images the GUI
  drew and encoded (each camera frame at most once: ``redraws`` counts the exceptions, an
  overlay change on a frame older than 0.25 s).

The session is operated as a user would: Enable, a click on the image, Start; then the
timed clicks set new targets while the robot moves.

The browser renders WebGL in software here (SwiftShader), which bounds ``image_hz``; a GPU
changes that figure, not the server's.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Any

import numpy as np

from app.backend.cli.args import parse
from app.backend.engine import commands as c
from app.bench.output import finish
from app.ui.config import GuiConfig

#: Counts decoded JPEG textures and records pointer-up times, before the page loads.
_INIT_SCRIPT = """
(() => {
  const imgUrls = new Set();
  window.__ddpmi = {decoded: [], pointerUps: []};
  const create = URL.createObjectURL.bind(URL);
  const revoke = URL.revokeObjectURL.bind(URL);
  URL.createObjectURL = (obj) => {
    const url = create(obj);
    if (obj && obj.type === 'image/jpeg') imgUrls.add(url);
    return url;
  };
  URL.revokeObjectURL = (url) => {
    if (imgUrls.delete(url)) window.__ddpmi.decoded.push(performance.now());
    return revoke(url);
  };
  window.addEventListener('pointerup', (e) => {
    window.__ddpmi.pointerUps.push(performance.timeOrigin + e.timeStamp);
  }, true);
})();
"""


@dataclasses.dataclass(frozen=True)
class GuiBenchConfig:
    """Options of ``ddpmi bench gui``."""

    json: bool = False
    """Print one JSON object (otherwise a short report)."""
    clicks: int = 30
    """Clicks on the camera image for the latency figure."""
    click_spacing_s: float = 0.6
    """Pause between clicks, s (longer than viser's click throttle under load)."""
    robot: str = "endowrist5"
    """Robot of the simulated session."""
    seed: int = 0
    """Seed of the clicked pixels and the session."""
    gui: GuiConfig = dataclasses.field(default_factory=GuiConfig)
    """The console's GUI settings (image rate, upscale, JPEG quality)."""


def _pct(xs: list[float], q: float) -> float | None:
    return round(float(np.percentile(xs, q)), 2) if xs else None


class _SubmitProbe:
    """Wraps ``engine.submit`` to stamp every ``SetTarget`` on arrival and on application."""

    def __init__(self, engine: Any) -> None:
        self.received: list[float] = []
        self.applied: list[float] = []
        inner = engine.submit

        def submit(cmd: c.Command):
            if not isinstance(cmd, c.SetTarget):
                return inner(cmd)
            self.received.append(time.time())
            fut = inner(cmd)
            fut.add_done_callback(lambda _f: self.applied.append(time.time()))
            return fut

        engine.submit = submit  # type: ignore[method-assign]


def run(cfg: GuiBenchConfig) -> dict[str, Any]:
    """Start a console, drive it from Chromium, return the figures."""
    from playwright.sync_api import sync_playwright

    from app.bench.step import _machine
    from app.ui import browser_driver as bd
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    app = ConsoleApp(
        ConsoleConfig(robot=cfg.robot, seed=cfg.seed, port=0, api_port=0, record=False, gui=cfg.gui)
    )
    load_before = os.getloadavg()
    app.start()
    try:
        engine, console = app.engine, app.console
        probe = _SubmitProbe(engine)
        dispatched: list[float] = []
        console.server.scene.on_click()(lambda _ev: dispatched.append(time.time()))
        rng = np.random.default_rng(cfg.seed)
        targets = [engine.parts.world.sample_target(rng) for _ in range(cfg.clicks + 1)]
        with sync_playwright() as pw:
            browser = bd.launch_browser(pw)
            ctx = browser.new_context(viewport=bd.VIEWPORT)
            ctx.add_init_script(_INIT_SCRIPT)
            page = ctx.new_page()
            page.goto(app.urls.gui)
            page.wait_for_function("() => !document.body.innerText.includes('Connecting...')")
            session = bd.session_for(console, set())
            bd.wait_view_settled(session)
            bd.close_notifications(page)
            # Operate as a user would: enable, click a target, start.
            page.get_by_role("button", name="Enable + home").click()
            bd.wait_for(lambda: engine.state.value == "HOMED", 30, "the arm to home")
            bd.click_pixel(page, session, *targets[0])
            bd.wait_for(lambda: engine.goal is not None, 5, "the first target")
            page.get_by_role("button", name="Start", exact=True).click()
            bd.wait_for(lambda: engine.state.value == "RUNNING", 5, "RUNNING")
            page.evaluate("() => { window.__ddpmi.pointerUps = []; window.__ddpmi.decoded = []; }")
            received0 = len(probe.received)
            # New targets while the robot moves: click latency, and the image rate of a
            # changing camera view (a still scene sends no images at all).
            live = console.live
            sent0, enc0, redraws0 = live.frames_sent, live.frames_encoded, live.redraws
            cam0, t0 = engine.latest_sample().index, time.monotonic()
            for u, v in targets[1:]:
                bd.click_pixel(page, session, u, v)
                page.wait_for_timeout(cfg.click_spacing_s * 1000)
            dt = time.monotonic() - t0
            sent, encoded = live.frames_sent - sent0, live.frames_encoded - enc0
            camera = engine.latest_sample().index - cam0
            redraws = live.redraws - redraws0
            decoded = page.evaluate("() => window.__ddpmi.decoded.length")
            ups = page.evaluate("() => window.__ddpmi.pointerUps")
            version = browser.version
            browser.close()
    finally:
        app.stop()
    dispatched = dispatched[-len(ups) :] if ups else []
    received = probe.received[received0:]
    applied = probe.applied[received0:]
    n = min(len(ups), len(received))
    lat = [(received[i] - ups[i] / 1e3) * 1e3 for i in range(n)]
    lat_dispatch = [(dispatched[i] - ups[i] / 1e3) * 1e3 for i in range(min(n, len(dispatched)))]
    lat_applied = [(applied[i] - ups[i] / 1e3) * 1e3 for i in range(min(n, len(applied)))]
    return {
        "click_to_command_ms_p95": _pct(lat, 95),
        "click_to_command_ms_median": _pct(lat, 50),
        "click_to_applied_ms_p95": _pct(lat_applied, 95),
        "click_to_server_ms_p95": _pct(lat_dispatch, 95),
        "click_to_server_ms_median": _pct(lat_dispatch, 50),
        "clicks": cfg.clicks,
        "clicks_received": len(received),
        "image_hz": round(decoded / dt, 2),
        "server_image_hz": round(sent / dt, 2),
        "encoded_hz": round(encoded / dt, 2),
        "camera_hz": round(camera / dt, 2),
        "redraws": redraws,
        "image_cap_hz": cfg.gui.image_hz,
        "window_s": round(dt, 2),
        "load_average": [round(x, 2) for x in (*load_before, *os.getloadavg())],
        "browser": f"Chromium {version} headless, software WebGL",
        "machine": _machine(),
    }


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi bench gui``."""
    cfg = parse(GuiBenchConfig, argv, "ddpmi bench gui")
    return finish(run(cfg), cfg.json, lambda result: _print(result, cfg))


def _print(result: dict, cfg: GuiBenchConfig) -> None:
    print(f"{result['browser']}; {result['machine']}")
    print(
        f"click -> SetTarget received: p95 {result['click_to_command_ms_p95']} ms, "
        f"median {result['click_to_command_ms_median']} ms ({result['clicks_received']}/{cfg.clicks} clicks)"
    )
    print(f"click -> applied by the loop: p95 {result['click_to_applied_ms_p95']} ms")
    print(
        f"image: {result['image_hz']} Hz decoded in the browser, {result['server_image_hz']} Hz sent,"
        f" {result['encoded_hz']} Hz encoded, camera {result['camera_hz']} Hz"
        f" ({result['redraws']} redraws)"
    )
    print(f"load average before (1, 5, 15 min) and after: {result['load_average']}")
