"""``ddpmi bench rerun``: how far the live Rerun viewer the console opens is behind the engine.

A real console (real-time simulator, recorder, live viewer; the GUI and API as usual) runs one
session: Enable + home, a target, Start, and a new target whenever the last one converged, so
the engine keeps stepping and the camera view keeps changing. ``--open-after-s`` into the
session, headless Chromium opens the viewer URL the console prints. Every ``--sample-s`` the
benchmark reads what the viewer shows (its Viewer Control state, see
:mod:`app.bench.viewer_state`): the time cursor of the recording on screen (the ``step`` the
views are drawn at; the viewer follows the live edge) and the latest wall time it received.

* ``viewer_lag_s``: wall time of the engine's latest step minus that of the step the viewer
  shows (each step's wall time is taken where the engine hands it to the recorder), at every
  checkpoint (``--checkpoints-s``, seconds of running session): the median of the samples of
  the last ``--window-s``.
* ``received_lag_s``: the same for the latest step the viewer has *received* (not only shown).
* ``first_shown_s``: from opening the page to the first sample with a step on screen (the
  viewer's own start: ~30 MB of WebAssembly to compile).
* ``viewer_fps``: animation frames the viewer drew per second; ``viewer_kbytes_per_s``: what
  the page received over the network (Chromium's CDP), both over the whole run.

The browser renders WebGL in software here (SwiftShader); a GPU changes these figures.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from app.backend.cli.args import parse
from app.backend.rerun_log.config import LiveStreamConfig
from app.bench.output import finish


@dataclasses.dataclass(frozen=True)
class RerunBenchConfig:
    """Options of ``ddpmi bench rerun``."""

    json: bool = False
    """Print one JSON object (otherwise a short report)."""
    checkpoints_s: tuple[float, ...] = (60.0, 600.0)
    """Seconds of running session at which the lag is reported; the run lasts to the last."""
    quick: bool = False
    """Checkpoints at 20 s and 60 s instead (a short check)."""
    open_after_s: float = 10.0
    """Seconds of running session before the browser opens the viewer (a late viewer)."""
    sample_s: float = 1.0
    """Seconds between two reads of the viewer's state."""
    window_s: float = 10.0
    """A checkpoint's figure is the median of the samples of this many seconds before it."""
    robot: str = "endowrist5"
    """Robot of the simulated session."""
    seed: int = 0
    """Seed of the session and of its targets."""
    width: int = 1400
    """Browser viewport width, CSS px."""
    height: int = 900
    """Browser viewport height, CSS px."""
    screenshot: Path | None = None
    """Save what the viewer shows at the end to this PNG."""
    live: LiveStreamConfig = dataclasses.field(default_factory=LiveStreamConfig)
    """What the console sends the live viewer (``--live.no-thin``: what the ``.rrd`` gets)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _StepClock:
    """Wall time of every step the engine hands to the recorder (wraps ``recorder.write``)."""

    def __init__(self, recorder: Any) -> None:
        self.wall: dict[int, float] = {}
        self.latest: int | None = None
        inner = recorder.write

        def write(rec: Any) -> None:
            self.wall[int(rec.step)] = float(rec.wall_time_s)
            self.latest = int(rec.step)
            inner(rec)

        recorder.write = write

    def lag_s(self, step: int | None) -> float | None:
        """Engine's latest step minus ``step``, in wall seconds (None if unknown)."""
        if step is None or self.latest is None or step not in self.wall:
            return None
        return max(0.0, self.wall[self.latest] - self.wall[step])


class _Driver(threading.Thread):
    """Keeps the session moving: a new target whenever the last one converged."""

    def __init__(self, engine: Any, seed: int) -> None:
        super().__init__(name="bench-rerun-driver", daemon=True)
        self.engine, self.rng = engine, np.random.default_rng([seed, 18])
        self.stop = threading.Event()
        self.targets = 0

    def target(self) -> None:
        from app.backend.engine import commands as c

        u, v = self.engine.parts.world.sample_target(self.rng)
        self.engine.submit_wait(c.SetTarget(u=float(u), v=float(v), source="bench"), timeout_s=30)
        self.targets += 1

    def run(self) -> None:
        from app.backend.engine import commands as c

        while not self.stop.wait(0.25):
            state = self.engine.state.value
            if state == "CONVERGED":
                self.target()
            elif state in ("PAUSED", "HOMED"):
                self.engine.submit_wait(c.Start(source="bench"), timeout_s=30)


def _median(xs: list[float]) -> float | None:
    return round(statistics.median(xs), 3) if xs else None


def _sample(page: Any, clock: _StepClock) -> dict[str, Any]:
    """One read of the viewer: the shown and received steps and their lags."""
    state = page.state()
    shown = state.shown if state is not None else None
    cursor = shown.cursor if shown is not None and shown.cursor_timeline == "step" else None
    received = None
    if shown is not None and "step" in shown.timelines:
        received = shown.timelines["step"].end
    return {
        "engine_step": clock.latest,
        "shown_step": cursor,
        "received_step": received,
        "lag_s": clock.lag_s(cursor),
        "received_lag_s": clock.lag_s(received),
    }


def run(cfg: RerunBenchConfig) -> dict[str, Any]:
    """Run the console session and the viewer; returns the figures."""
    from playwright.sync_api import sync_playwright

    from app.backend.engine import commands as c
    from app.backend.rerun_log.session_stream import rrd_content
    from app.bench.progress import bar, note
    from app.bench.step import _machine
    from app.bench.viewer_probe import ViewerPage
    from app.ui import browser_driver as bd
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    checkpoints = sorted((20.0, 60.0) if cfg.quick else cfg.checkpoints_s)
    tmp = Path(tempfile.mkdtemp(prefix="ddpmi-bench-rerun-"))
    app = ConsoleApp(
        ConsoleConfig(
            robot=cfg.robot,  # type: ignore[arg-type]
            seed=cfg.seed,
            port=0,
            api_port=0,
            recordings=tmp,
            rerun_port=_free_port(),
            rerun_grpc_port=_free_port(),
            live=cfg.live,
        )
    )
    load_before = os.getloadavg()
    urls = app.start()
    samples: list[tuple[float, dict[str, Any]]] = []
    try:
        if not urls.rerun:
            raise RuntimeError(f"the console serves no Rerun viewer: {urls.rerun_note}")
        engine = app.engine
        assert engine is not None
        clock = _StepClock(app.recorder)
        engine.submit_wait(c.Enable(home=True, source="bench"), timeout_s=60)
        driver = _Driver(engine, cfg.seed)
        driver.target()
        engine.submit_wait(c.Start(source="bench"), timeout_s=30)
        t0 = time.monotonic()
        driver.start()
        with sync_playwright() as pw, bar(checkpoints[-1], "bench rerun", unit="s") as progress:
            browser = bd.launch_browser(pw)
            while time.monotonic() - t0 < cfg.open_after_s:
                time.sleep(0.1)
            page = ViewerPage(browser, urls.rerun, {"width": cfg.width, "height": cfg.height})
            page.wait_started(120.0)
            t_open, frames0 = time.monotonic(), page.frames()
            page.bytes_received = 0  # the viewer's own files (~30 MB of wasm) are not data
            last_t = 0.0
            # until a sample at or after the last checkpoint (a slow start may pass it)
            while not samples or samples[-1][0] < checkpoints[-1]:
                page.pump(cfg.sample_s)
                samples.append((time.monotonic() - t0, _sample(page, clock)))
                t = samples[-1][0]
                progress.update(int(min(t, checkpoints[-1])) - progress.n)
                if any(last_t < cp <= t for cp in checkpoints):
                    note(f"{t:.0f} s: {samples[-1][1]}")
                last_t = t
            window = time.monotonic() - t_open
            fps = (page.frames() - frames0) / window
            kbytes = page.bytes_received / 1e3 / window
            if cfg.screenshot is not None:
                page.screenshot(str(cfg.screenshot))
            version = browser.version
            browser.close()
        driver.stop.set()
        driver.join(5)
        session_dir = app.recorder.directory
    finally:
        app.stop()
    rows, static = rrd_content(Path(session_dir) / "session.rrd")
    shutil.rmtree(tmp, ignore_errors=True)  # the session's recording: only its counts are kept
    shown_at = [t for t, s in samples if s["shown_step"] is not None]
    first_shown = round(shown_at[0] - cfg.open_after_s, 1) if shown_at else None

    def at(cp: float, key: str) -> float | None:
        # the samples of the window before ``cp``; a viewer too busy to answer that often
        # gets the first sample read after ``cp`` instead
        vals = [s[key] for t, s in samples if cp - cfg.window_s <= t <= cp + cfg.sample_s]
        vals = vals or [s[key] for t, s in samples if t > cp][:1]
        return _median([v for v in vals if v is not None])

    return {
        "viewer_lag_s": {f"{cp:g}": at(cp, "lag_s") for cp in checkpoints},
        "received_lag_s": {f"{cp:g}": at(cp, "received_lag_s") for cp in checkpoints},
        "goal_s": 1.0,
        "first_shown_s": first_shown,
        "viewer_fps": round(fps, 2),
        "viewer_kbytes_per_s": round(kbytes, 1),
        "engine_steps": clock.latest,
        "targets": driver.targets,
        "recording_entities": len(set(rows) | static),
        "recording_rows": sum(rows.values()),
        "samples": [{"t_s": round(t, 1), **s} for t, s in samples],
        "live": dataclasses.asdict(cfg.live),
        "open_after_s": cfg.open_after_s,
        "viewport": [cfg.width, cfg.height],
        "load_average": [round(x, 2) for x in (*load_before, *os.getloadavg())],
        "browser": f"Chromium {version} headless, software WebGL",
        "machine": _machine(),
    }


def _print(result: dict[str, Any]) -> None:
    print(f"{result['browser']}; {result['machine']}")
    for cp, lag in result["viewer_lag_s"].items():
        print(
            f"after {cp} s: viewer shows a step {lag} s behind the engine "
            f"(received {result['received_lag_s'][cp]} s behind)"
        )
    print(
        f"viewer: {result['viewer_fps']} frames/s, {result['viewer_kbytes_per_s']} kB/s received;"
        f" recording: {result['recording_entities']} entities, {result['recording_rows']} rows"
    )


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi bench rerun``."""
    cfg = parse(RerunBenchConfig, argv, "ddpmi bench rerun", __doc__)
    if not cfg.checkpoints_s or min(cfg.checkpoints_s) <= cfg.open_after_s or cfg.sample_s <= 0:
        print(
            "ddpmi bench rerun: --checkpoints-s must be later than --open-after-s, --sample-s > 0",
            file=sys.stderr,
        )
        return 2
    return finish(run(cfg), cfg.json, _print)
