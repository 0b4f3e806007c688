"""``ddpmi bench record``: recording cost on the control thread, recording size, logger CPU.

A paced session (``--hz``, default 25 Hz, one new 320x240 camera frame per step) is fed to a
:class:`~app.backend.recording.Recorder` (MCAP + ``.rrd``, optionally the live viewer).
The steps are real records of a simulated session (MuJoCo camera and tracker), re-stamped
and cycled; ``--frames synthetic`` uses drawn frames instead, ``--noise`` adds sensor noise
(real endoscope video compresses worse than rendered frames).

``--json`` prints one object with ``log_ms_per_step`` (median time of ``Recorder.write`` on
the calling thread, ms; also p99 and max), ``mb_per_min`` (MCAP + rrd + manifest, MB per
minute of session), ``logger_cpu_ms_per_step`` and ``logger_cpu_percent`` (the logger
process's own CPU time, all its threads, between open and close), the time ``open`` and
``close`` take (close includes compacting the ``.rrd``), and the drop counters; and the
cost of the MCAP's periodic flush (what bounds a SIGKILL's loss to ``flush_interval_s``):
``mcap_flushes``, ``mcap_flush_ms_mean`` / ``_max`` (time in the logger per flush: closing,
compressing and writing a chunk) and ``mcap_flush_cpu_percent`` (its share of the session).
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path
from typing import Literal

import numpy as np

from app.backend.cli.args import parse
from app.backend.engine.telemetry import StepRecord
from app.backend.recording.config import RecorderConfig
from app.backend.recording.meta import SessionMeta
from app.bench.output import finish, print_fields


@dataclasses.dataclass(frozen=True)
class RecordBenchConfig:
    """Options of ``ddpmi bench record``."""

    json: bool = False
    """Print one JSON object."""
    seconds: float = 20.0
    """Length of the paced session, s."""
    hz: float = 25.0
    """Step (and camera frame) rate, Hz."""
    frames: Literal["sim", "synthetic"] = "sim"
    """``sim``: records of a simulated session (rendered frames); ``synthetic``: drawn."""
    noise: float = 0.0
    """Gaussian sensor noise added to every frame, grey levels (sigma)."""
    video: Literal["h264", "jpeg"] = "jpeg"
    """Camera encoding in the ``.rrd``."""
    live: bool = False
    """Also serve the live viewer (gRPC + web on free ports)."""
    seed: int = 0
    """Seed of the simulated session and of the noise."""
    flush_interval_s: float = RecorderConfig.flush_interval_s
    """MCAP flush period, s (the recorder's default; what a SIGKILL loses)."""


def _source(cfg: RecordBenchConfig) -> tuple[list[StepRecord], SessionMeta, str]:
    """Step records to cycle through, their meta, and where they came from."""
    from app.backend.recording.synthetic import synthetic_meta, synthetic_steps

    if cfg.frames == "sim":
        try:
            return _sim_source(cfg.seed) + ("sim",)
        except Exception as exc:  # noqa: BLE001 - no renderer here: say so and go on
            print(
                f"bench record: simulated frames unavailable ({exc}); synthetic frames",
                file=sys.stderr,
            )
    return list(synthetic_steps(100, seed=cfg.seed)), synthetic_meta(), "synthetic"


def _sim_source(seed: int) -> tuple[list[StepRecord], SessionMeta]:
    from app.backend.engine import EngineConfig, SessionEngine
    from app.backend.engine import commands as c
    from app.backend.recording.engine_meta import meta_from_engine
    from app.backend.session.factory import build_parts
    from app.backend.session.presets import method_config

    parts, factory = build_parts("sim", "endowrist5", "free", seed)
    ctrl = method_config("paper", "endowrist5", len(parts.arm.joint_names))
    engine = SessionEngine(parts, ctrl, EngineConfig(method="paper"), factory=factory)
    try:
        meta = meta_from_engine(engine)
        u, v = parts.world.sample_target(np.random.default_rng([seed, 11]))
        for cmd in (c.Enable(home=True), c.SetTarget(u=float(u), v=float(v)), c.Start()):
            engine.submit_wait(cmd)
        records = [engine.step() for _ in range(120)]
    finally:
        engine.close()
    return [r for r in records if r.frame is not None], meta


def _paced_steps(source: list[StepRecord], n: int, hz: float, noise: float, seed: int):
    """``n`` records cycled from ``source``, re-stamped as a live session at ``hz``."""
    from app.interfaces.camera import Frame

    rng = np.random.default_rng(seed)
    t0 = time.time()
    out = []
    for k in range(n):
        r = source[k % len(source)]
        img = r.frame.image
        if noise > 0:
            img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
        out.append(
            dataclasses.replace(
                r,
                step=k,
                t_s=k / hz,
                wall_time_s=t0 + k / hz,
                frame=Frame(img, k / hz, k),
                events=(),
            )
        )
    return out


def _free_ports(k: int) -> list[int]:
    import socket

    socks = [socket.socket() for _ in range(k)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def run(cfg: RecordBenchConfig) -> dict:
    """Run the benchmark; returns the figures."""
    import psutil

    from app.backend.recording.recorder import Recorder
    from app.backend.rerun_log.config import RerunLogConfig, ViewerConfig

    source, meta, origin = _source(cfg)
    n = max(1, round(cfg.seconds * cfg.hz))
    steps = _paced_steps(source, n, cfg.hz, cfg.noise, cfg.seed)
    h, w = steps[0].frame.image.shape[:2]
    with tempfile.TemporaryDirectory(prefix="ddpmi-bench-record-") as tmp:
        viewer = None
        if cfg.live:
            web, grpc = _free_ports(2)
            viewer = ViewerConfig(web_port=web, grpc_port=grpc)
        rcfg = RecorderConfig(
            root=Path(tmp),
            viewer=viewer,
            rerun=RerunLogConfig(video=cfg.video),
            flush_interval_s=cfg.flush_interval_s,
        )
        with Recorder(rcfg) as rec:
            rec.start()
            logger = psutil.Process(rec.logger_pid)
            t_open = time.perf_counter()
            rec.open(meta)
            open_s = time.perf_counter() - t_open
            cpu0 = sum(logger.cpu_times()[:2])  # steady state: without start-up imports
            times = np.empty(n)
            period, tick = 1.0 / cfg.hz, time.perf_counter()
            for i, s in enumerate(steps):
                t = time.perf_counter()
                rec.write(s)
                times[i] = time.perf_counter() - t
                tick += period
                time.sleep(max(0.0, tick - time.perf_counter()))
            while rec.health().queue_length > 0 and time.perf_counter() < tick + 10:
                time.sleep(0.01)  # let the logger finish the last steps before reading CPU
            time.sleep(0.3)  # one batcher tick
            cpu = sum(logger.cpu_times()[:2]) - cpu0
            health = rec.health()
            t_close = time.perf_counter()
            manifest = rec.close({"status": "bench"}) or {}
            close_s = time.perf_counter() - t_close
            directory = rec.directory
            sizes = {p.name: p.stat().st_size for p in directory.iterdir()}
    minutes = n / cfg.hz / 60.0
    ms = times * 1e3
    st = manifest.get("stats", {})
    flushes = int(st.get("mcap_flushes", 0))
    flush_ms = float(st.get("mcap_flush_ms_total", 0.0))
    return {
        "log_ms_per_step": round(float(np.median(ms)), 4),
        "log_ms_p99": round(float(np.percentile(ms, 99)), 4),
        "log_ms_max": round(float(ms.max()), 3),
        "mb_per_min": round(sum(sizes.values()) / 1e6 / minutes, 3),
        "mcap_mb_per_min": round(sizes.get("session.mcap", 0) / 1e6 / minutes, 3),
        "rrd_mb_per_min": round(sizes.get("session.rrd", 0) / 1e6 / minutes, 3),
        "logger_cpu_ms_per_step": round(cpu * 1e3 / n, 3),
        "logger_cpu_percent": round(100.0 * cpu / (n / cfg.hz), 1),
        "open_s": round(open_s, 3),
        "close_s": round(close_s, 3),
        "steps": n,
        "hz": cfg.hz,
        "resolution": [w, h],
        "frames": origin,
        "noise": cfg.noise,
        "video": cfg.video,
        "live": cfg.live,
        "steps_dropped": health.steps_dropped,
        "frames_dropped": health.frames_dropped,
        "rerun_frames_skipped": int(st.get("rerun_frames_skipped", 0)),
        "flush_interval_s": cfg.flush_interval_s,
        "mcap_flushes": flushes,
        "mcap_flush_ms_mean": round(flush_ms / flushes, 3) if flushes else None,
        "mcap_flush_ms_max": st.get("mcap_flush_ms_max"),
        "mcap_flush_cpu_percent": round(100.0 * flush_ms / 1e3 / (n / cfg.hz), 2),
        "targets": {"log_ms_per_step": 0.2, "mb_per_min": 10.0},
    }


def main(argv: list[str]) -> int:
    """``ddpmi bench record [--json] ...``."""
    cfg = parse(RecordBenchConfig, argv, "ddpmi bench record", __doc__)
    return finish(run(cfg), cfg.json, lambda res: print_fields(res, 24))
