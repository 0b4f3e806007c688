"""``ddpmi bench soak``: one hour of simulated time in lockstep, with the rendered camera and
the marker tracker closing the loop and the recorder writing MCAP + ``.rrd``.

The session never idles: whenever it converges (or after ``retarget_s`` without), the next
target of a fixed, reachable pool is set and the run goes on. Every ``sample_s`` of sim time
the bench samples the resident memory (RSS) of this process and of the recorder's logger
process, and the loop rate (control steps per wall-clock second since the last sample).

``--json`` prints ``rss_growth_mb`` (this process + logger, last sample minus the one
after the warm-up; also ``rss_growth_session_mb`` and ``rss_growth_logger_mb`` apart; each
sample is ``[sim s, total MB, loop Hz, session MB, logger MB]``), ``loop_hz_first`` / ``loop_hz_last`` (median of the first and last
tenth of the rate samples), ``rate_ratio`` (last / first; 1 = no decay), the pass flags
against the targets (growth < 50 MB, ratio > 0.8), and the session's counts (steps,
targets, convergences, faults, recording size and drops). ``--quick``: two minutes of
simulated time (about 40 s here). Rates are wall-clock figures: on a loaded machine they
vary with the load, not with the session.

``--load N`` runs the other soak: a real-time console beside N CPU-bound processes (and a
browser), counting spurious watchdog holds per hour beside injected faults
(:mod:`app.bench.soak_load`).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from app.backend.cli.args import parse
from app.backend.session.presets import DEFAULT_METHOD, MethodName
from app.bench.output import finish, print_fields


@dataclasses.dataclass(frozen=True)
class SoakConfig:
    """Options of ``ddpmi bench soak``."""

    json: bool = False
    """Print one JSON object."""
    quick: bool = False
    """Two minutes of simulated time instead of ``sim_s``."""
    sim_s: float = 3600.0
    """Simulated time of the session, s (one hour)."""
    robot: str = "endowrist5"
    """Robot."""
    scene: str = "free"
    """Scene."""
    method: MethodName = DEFAULT_METHOD
    """Controller preset."""
    render: bool = True
    """Close the loop through the rendered camera and the tracker (False: ground truth)."""
    record: bool = True
    """Record the session (MCAP + ``.rrd``) into a temporary folder."""
    rrd: bool = True
    """Also write the Rerun ``.rrd`` (``--no-rrd``: MCAP only; tells the two apart)."""
    retarget_s: float = 40.0
    """A new target after this long without convergence, s of sim time."""
    sample_s: float = 30.0
    """Memory and rate sampling period, s of sim time (``--quick``: 5 s)."""
    seed: int = 0
    """Seed of the world and of the target pool."""
    load: int = 0
    """CPU-bound processes to run beside the session. 0: the lockstep soak above; > 0: a
    whole console in real time on a loaded machine, counting spurious watchdog holds beside
    injected camera faults (see :mod:`app.bench.soak_load`)."""
    load_s: float = 600.0
    """With ``--load``: wall time of the real-time session, s (``--quick``: 90 s)."""
    inject_every_s: float = 30.0
    """With ``--load``: a fault is injected this long after the previous one ended, s."""
    inject_s: float = 3.0
    """With ``--load``: how long each injected fault lasts, s (longer than the tracking
    timeout, so that each must end in a FAULT)."""
    browser: bool = True
    """With ``--load``: headless Chromium shows the GUI meanwhile (if installed)."""


def _rss_mb(pids: list[int]) -> float:
    import psutil

    total = 0
    for pid in pids:
        try:
            total += psutil.Process(pid).memory_info().rss
        except psutil.Error:
            pass
    return total / 1e6


def _engine(cfg: SoakConfig):
    from app.backend.engine import EngineConfig, SessionEngine
    from app.backend.session.factory import SimOptions, sim_parts
    from app.backend.session.presets import method_config

    parts = sim_parts(cfg.robot, cfg.scene, cfg.seed, SimOptions(render=cfg.render))
    ctrl = method_config(cfg.method, cfg.robot, len(parts.arm.joint_names))
    return SessionEngine(parts, ctrl, EngineConfig(method=cfg.method))


def _submit(engine, cmd) -> None:
    res = engine.submit_wait(cmd)
    if not res.ok:
        raise RuntimeError(f"soak: {type(cmd).__name__} refused: {res.message}")


def run(cfg: SoakConfig) -> dict[str, Any]:
    """Run the soak session; returns the figures."""
    from app.backend.engine import commands as c
    from app.backend.engine.telemetry import EngineState

    sim_s = 120.0 if cfg.quick else cfg.sim_s
    sample_s = 5.0 if cfg.quick else cfg.sample_s
    engine = _engine(cfg)
    world = engine.parts.world
    rng = np.random.default_rng([cfg.seed, 23])
    pool = [world.sample_target(rng) for _ in range(6)]
    pids = [os.getpid()]
    recorder = None
    tmp = tempfile.TemporaryDirectory(prefix="ddpmi-bench-soak-")
    try:
        if cfg.record:
            from app.backend.recording.config import RecorderConfig
            from app.backend.recording.engine_meta import meta_from_engine
            from app.backend.recording.recorder import Recorder

            recorder = Recorder(RecorderConfig(root=Path(tmp.name), rrd=cfg.rrd))
            recorder.start()
            recorder.open(meta_from_engine(engine))
            engine.add_sink(recorder)
            if recorder.logger_pid is not None:
                pids.append(recorder.logger_pid)
        _submit(engine, c.Enable(home=True, source="soak"))
        counts = {"targets": 0, "converged": 0, "faults": 0, "unreachable": 0}
        samples: list[tuple[float, ...]] = []  # (sim s, RSS MB, loop Hz, session MB, logger MB)
        period = engine.period_s
        n_steps = int(round(sim_s / period))
        per_sample = max(1, int(round(sample_s / period)))
        since_goal = 0.0
        t_wall = time.perf_counter()
        t_start = t_wall
        from app.bench.progress import track

        for k in track(range(n_steps), "soak", unit="step"):
            if k == 0 or since_goal >= cfg.retarget_s or engine.state is not EngineState.RUNNING:
                if engine.state is EngineState.FAULT:
                    counts["faults"] += 1
                    _submit(engine, c.Enable(home=True, source="soak"))
                u, v = pool[counts["targets"] % len(pool)]
                _submit(engine, c.SetTarget(u=float(u), v=float(v), source="soak"))
                if engine.state is EngineState.PAUSED:
                    _submit(engine, c.Resume(source="soak"))
                elif engine.state is not EngineState.RUNNING:
                    _submit(engine, c.Start(source="soak"))
                counts["targets"] += 1
                since_goal = 0.0
            rec = engine.step()
            since_goal += period
            for ev in rec.events:
                if ev.kind in ("converged", "unreachable"):
                    counts[ev.kind] += 1
            if (k + 1) % per_sample == 0:
                now = time.perf_counter()
                own, logger = _rss_mb(pids[:1]), _rss_mb(pids[1:])
                samples.append(
                    ((k + 1) * period, own + logger, per_sample / (now - t_wall), own, logger)
                )
                t_wall = now
        wall_s = time.perf_counter() - t_start
        health = recorder.health() if recorder is not None else None
        size_mb = None
        if recorder is not None:
            engine.remove_sink(recorder)
            recorder.close({"status": "soak", "steps": engine.step_index})
            directory = recorder.directory
            size_mb = sum(p.stat().st_size for p in directory.iterdir()) / 1e6
        return _figures(cfg, sim_s, samples, counts, wall_s, engine.step_index, health, size_mb)
    finally:
        engine.close()
        if recorder is not None:
            recorder.shutdown()
        tmp.cleanup()


def _figures(cfg, sim_s, samples, counts, wall_s, steps, health, size_mb) -> dict[str, Any]:
    rss = np.array([s[1] for s in samples])
    hz = np.array([s[2] for s in samples])
    tenth = max(1, len(samples) // 10)
    warm = min(1, len(samples) - 1)  # the first sample still holds start-up allocations
    growth = float(rss[-1] - rss[warm]) if len(rss) else float("nan")
    own = np.array([s[3] for s in samples])
    logger = np.array([s[4] for s in samples])
    first, last = float(np.median(hz[:tenth])), float(np.median(hz[-tenth:]))
    ratio = last / first if first > 0 else float("nan")
    return {
        "sim_s": sim_s,
        "wall_s": round(wall_s, 1),
        "steps": int(steps),
        "render": cfg.render,
        "record": cfg.record,
        "rss_start_mb": round(float(rss[warm]), 1) if len(rss) else None,
        "rss_end_mb": round(float(rss[-1]), 1) if len(rss) else None,
        "rss_max_mb": round(float(rss.max()), 1) if len(rss) else None,
        "rss_growth_mb": round(growth, 1),
        "rss_growth_session_mb": round(float(own[-1] - own[warm]), 1) if len(own) else None,
        "rss_growth_logger_mb": round(float(logger[-1] - logger[warm]), 1) if len(own) else None,
        "loop_hz_first": round(first, 1),
        "loop_hz_last": round(last, 1),
        "rate_ratio": round(ratio, 3),
        "memory_ok": bool(growth < 50.0),
        "rate_ok": bool(ratio > 0.8),
        **counts,
        "recording_mb": None if size_mb is None else round(size_mb, 1),
        "steps_dropped": None if health is None else health.steps_dropped,
        "frames_dropped": None if health is None else health.frames_dropped,
        "samples": [[round(x, 1) for x in sample] for sample in samples],
        "targets_limit": {"rss_growth_mb": 50.0, "rate_ratio": 0.8, "quick_wall_s": 50.0},
    }


def main(argv: list[str]) -> int:
    """``ddpmi bench soak [--quick] [--json] ...``."""
    cfg = parse(SoakConfig, argv, "ddpmi bench soak", __doc__)
    if cfg.load > 0:
        from app.bench.soak_load import run_load

        return finish(run_load(cfg), cfg.json, lambda res: print_fields(res, 16))
    return finish(run(cfg), cfg.json, lambda res: print_fields(res, 16, skip=("samples",)))
