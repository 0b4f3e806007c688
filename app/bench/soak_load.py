"""``ddpmi bench soak --load N``: the watchdogs on a loaded machine, in real time.

A whole console (real-time simulator, rendering and tracking threads, viser GUI, API; no
recorder) runs a never-idle session (a new reachable target whenever it converges) while
``N`` CPU-bound processes run beside it and, with ``--browser``, headless Chromium shows the
GUI (software WebGL: the heaviest client there is). Every ``inject_every_s`` a fault is
injected on purpose at the camera, alternately

* ``camera lost``: the camera's reads come back empty for ``inject_s``;
* ``markers lost``: frames keep coming but the tip markers are not found for ``inject_s``.

Each must be caught: no command while it lasts, and a FAULT naming it (then the bench
enables, homes and goes on). Every other watchdog report (a hold for a late frame, a frame
gap, stale arm feedback, lost tracking, a FAULT) is *spurious*: the machine was slow, not
faulty. ``--json`` prints ``spurious_holds`` and ``spurious_holds_per_hour`` (goal 0) beside
``faults_injected`` and ``faults_caught`` (goal: all), with the messages of both.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

#: Event kinds and levels that are watchdog reports.
WATCHDOG_KINDS = ("tracking", "arm", "fault")
#: Seconds after an injection ends during which its consequences are expected.
GRACE_S = 3.0
#: Injected faults in turn: (name, words of the FAULT reason that catches it).
INJECTIONS = (("camera lost", ("no camera frame",)), ("markers lost", ("tracking lost",)))


class _InjectingSource:
    """The console's real source; loses the camera or the markers while told to."""

    def __init__(self, inner: Any, roles: dict) -> None:
        self.inner, self.tip = inner, list(roles.get("tip", [0]))
        self.kind: str | None = None

    def sample(self) -> Any:
        s = self.inner.sample()
        if s is None or self.kind is None:
            return s
        if self.kind == "camera lost":
            return None
        from app.interfaces.tracker import PointStatus

        pts, status = np.array(s.points, dtype=float), list(s.status)
        for i in self.tip:
            pts[i], status[i] = np.nan, PointStatus.LOST
        return s._replace(points=pts, status=tuple(status))

    def close(self) -> None:
        self.inner.close()


class _Collect:
    """Engine sink: every step's status and command, and every event, with wall time."""

    def __init__(self) -> None:
        self.steps: list[tuple[float, str, bool]] = []  # (monotonic s, status, commanded)
        self.events: list[tuple[float, Any]] = []

    def write(self, rec: Any) -> None:
        now = time.monotonic()
        self.steps.append((now, rec.controller_status, bool(np.any(rec.dtheta != 0))))
        self.events.extend((now, ev) for ev in rec.events)


def _open_browser(url: str) -> tuple[Any, Any] | None:
    """Headless Chromium on the GUI (None when Playwright or Chromium is missing)."""
    try:
        from playwright.sync_api import sync_playwright

        from app.ui import browser_driver as bd
    except ImportError:
        return None
    if not os.path.exists(bd.CHROMIUM):
        return None
    pw = sync_playwright().start()
    browser = bd.launch_browser(pw)
    bd.open_console(browser, url, timeout_s=120.0)
    return pw, browser


def _keep_busy(engine: Any, pool: list, counts: dict) -> None:
    """A new target whenever the session is idle, converged or faulted (after an enable)."""
    from app.backend.engine import commands as c
    from app.backend.engine.telemetry import EngineState

    state = engine.state
    if state is EngineState.RUNNING:
        return
    if state in (EngineState.FAULT, EngineState.DISABLED, EngineState.ENABLED):
        if not engine.submit_wait(c.Enable(home=True, source="soak"), 120).ok:
            return
    u, v = pool[counts["targets"] % len(pool)]
    engine.submit_wait(c.SetTarget(u=float(u), v=float(v), source="soak"), 30)
    counts["targets"] += 1
    if engine.state is EngineState.PAUSED:
        engine.submit_wait(c.Resume(source="soak"), 30)
    elif engine.state is not EngineState.RUNNING:
        engine.submit_wait(c.Start(source="soak"), 30)


def run_load(cfg: Any) -> dict[str, Any]:
    """Run the loaded real-time soak of ``cfg`` (a ``SoakConfig``); returns the figures."""
    from app.backend.engine import commands as c
    from app.bench.step import _machine
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    wall_s = 90.0 if cfg.quick else cfg.load_s
    load_before = os.getloadavg()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(cfg.load)]
    app = ConsoleApp(
        ConsoleConfig(
            robot=cfg.robot,
            scene=cfg.scene,
            method=cfg.method,
            seed=cfg.seed,
            port=0,
            api_port=0,
            record=False,
        )
    )
    browser = None
    try:
        urls = app.start()
        engine = app.engine
        assert engine is not None  # started
        if cfg.browser:
            browser = _open_browser(urls.gui)
        assert engine.submit_wait(c.AcquireControl(force=True, source="soak"), 30).ok
        source = _InjectingSource(engine.parts.source, engine.parts.roles)
        engine.parts.source = source
        sink = _Collect()
        engine.add_sink(sink)
        rng = np.random.default_rng([cfg.seed, 29])
        pool = [engine.parts.world.sample_target(rng) for _ in range(6)]
        counts = {"targets": 0}
        windows: list[dict[str, Any]] = []  # the injections
        t0 = time.monotonic()
        next_inject = t0 + cfg.inject_every_s
        while (now := time.monotonic()) - t0 < wall_s:
            running = engine.state.value in ("RUNNING", "CONVERGED")  # the watchdogs are armed
            if (
                source.kind is None
                and running
                and now >= next_inject
                and now - t0 < wall_s - 2 * GRACE_S
            ):
                name, words = INJECTIONS[len(windows) % len(INJECTIONS)]
                windows.append({"kind": name, "start": now, "words": words})
                source.kind = name
            if source.kind is not None and now - windows[-1]["start"] >= cfg.inject_s:
                source.kind, windows[-1]["end"] = None, now
                next_inject = now + cfg.inject_every_s
            _keep_busy(engine, pool, counts)
            time.sleep(0.1)
        elapsed = time.monotonic() - t0
        engine.remove_sink(sink)
        return _figures(
            cfg, sink, windows, counts, elapsed, browser is not None, load_before, _machine()
        )
    finally:
        if browser is not None:
            try:
                browser[1].close()
                browser[0].stop()
            except Exception:  # noqa: BLE001 - the bench's figures matter more
                pass
        app.stop()
        for h in hogs:
            h.kill()
            h.wait()


def _figures(cfg, sink, windows, counts, elapsed, browser, load_before, machine) -> dict:
    for w in windows:
        w.setdefault("end", w["start"] + cfg.inject_s)

    def injected(t: float) -> dict | None:
        return next((w for w in windows if w["start"] <= t <= w["end"] + GRACE_S), None)

    spurious, caught = [], []
    for t, ev in sink.events:
        if ev.kind not in WATCHDOG_KINDS or ev.level == "info":
            continue
        w = injected(t)
        if w is None:
            spurious.append(ev.message)
        elif ev.kind == "fault" and any(word in ev.message for word in w["words"]):
            w["caught"] = ev.message
    for w in windows:  # held: nothing commanded while the camera gave no usable frame
        during = [s for s in sink.steps if w["start"] <= s[0] <= w["end"] + GRACE_S]
        w["held"] = all(
            not cmd for _, status, cmd in during if status in ("no_frame", "hold_invalid")
        )
        caught.append(bool(w.get("caught")) and w["held"])
    steps = sink.steps
    statuses: dict[str, int] = {}
    for _, status, _ in steps:
        statuses[status] = statuses.get(status, 0) + 1
    converged = sum(1 for _, ev in sink.events if ev.kind == "converged")
    hours = elapsed / 3600.0
    return {
        "mode": "realtime-load",
        "wall_s": round(elapsed, 1),
        "load_processes": cfg.load,
        "browser": browser,
        "steps": len(steps),
        "loop_hz": round(len(steps) / elapsed, 2) if elapsed > 0 else None,
        "statuses": statuses,
        "targets": counts["targets"],
        "converged": converged,
        "spurious_holds": len(spurious),
        "spurious_holds_per_hour": round(len(spurious) / hours, 1) if hours > 0 else None,
        "spurious": spurious[:20],
        "faults_injected": len(windows),
        "faults_caught": int(sum(caught)),
        "injected": [
            {
                "kind": w["kind"],
                "t_s": round(w["start"] - windows[0]["start"], 1),
                "caught": w.get("caught"),
                "held": w["held"],
            }
            for w in windows
        ],
        "inject_s": cfg.inject_s,
        "load_average": [round(x, 2) for x in (*load_before, *os.getloadavg())],
        "machine": machine,
    }
