"""A session process for the crash tests: records synthetic steps until it is killed.

usage: session_child.py DIR [--handlers] [--fsize BYTES] [--steps N] [--hz HZ] [--flush S] [--size WxH]
       [--no-rrd] [--lossless]
Prints each written step number on stdout (flushed).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

from app.backend.recording.config import RecorderConfig
from app.backend.recording.recorder import Recorder
from app.backend.recording.sink import install_signal_handlers
from app.backend.recording.synthetic import synthetic_meta, synthetic_steps


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("directory", type=Path)
    p.add_argument("--handlers", action="store_true")
    p.add_argument("--fsize", type=int, default=0)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--hz", type=float, default=100.0)
    p.add_argument("--flush", type=float, default=RecorderConfig.flush_interval_s)
    p.add_argument("--size", default="320x240", help="frame WIDTHxHEIGHT")
    p.add_argument("--no-rrd", action="store_true", help="MCAP only")
    p.add_argument("--lossless", action="store_true", help="block instead of dropping")
    a = p.parse_args()
    if a.fsize:  # a full disk, as far as this process tree is concerned
        resource.setrlimit(resource.RLIMIT_FSIZE, (a.fsize, resource.RLIM_INFINITY))
    rec = Recorder(
        RecorderConfig(
            directory=a.directory,
            queue_size=32,
            flush_interval_s=a.flush,
            rrd=not a.no_rrd,
            lossless=a.lossless,
        )
    )
    if a.handlers:
        install_signal_handlers([rec])
    rec.open(synthetic_meta())
    print("open", flush=True)
    width, height = (int(x) for x in a.size.split("x"))
    try:
        for s in synthetic_steps(a.steps, seed=1, width=width, height=height):
            rec.write(s)
            print(s.step, flush=True)
            time.sleep(1.0 / a.hz)
    except KeyboardInterrupt:
        return 130
    manifest = rec.close({"status": "done"})
    h = rec.health()  # after close: the logger has seen every step
    events = [(e.kind, e.level, e.message) for e in rec.drain_events()]
    print("health", json.dumps(dict(h._asdict(), directory=str(h.directory))), flush=True)
    print("events", json.dumps(events), flush=True)
    print("stats", json.dumps(manifest["stats"] if manifest else None), flush=True)
    rec.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
