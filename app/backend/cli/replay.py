"""``ddpmi replay DIR --mode view|recompute|rerun-sim``: replay a recording.

* ``view``: re-log the session to Rerun on its original timeline. Serves the web viewer
  and prints its URL (Ctrl-C to stop); ``--save PATH.rrd`` writes a file instead (headless).
* ``recompute``: feed the recorded measurements through the controller offline and check
  that it reproduces the recorded Δθ bit for bit; prints the first divergence (exit 1).
* ``rerun-sim``: run the recorded goal again in the simulator with the recorded seed and
  compare the outcome (exit 1 when it differs).

Exit code 2 when the recording is missing or damaged (the message names what).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Annotated, Literal

import tyro

from app.backend.cli.args import parse
from app.backend.recording.errors import RecordingError
from app.backend.rerun_log.config import RerunLogConfig, ViewerConfig


@dataclasses.dataclass(frozen=True)
class ReplayArgs:
    """Replay a recording."""

    directory: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="DIR")]
    """Recording folder (holds manifest.json and session.mcap)."""
    mode: Literal["view", "recompute", "rerun-sim"] = "view"
    """What to do with it."""
    save: Path | None = None
    """view: write the re-logged session to this .rrd instead of serving the viewer."""
    viewer: ViewerConfig = ViewerConfig()
    """view: ports of the web viewer (served when --save is not given)."""
    video: Literal["h264", "jpeg"] = "jpeg"
    """view: camera encoding in the re-log (jpeg reuses the recorded bytes: fastest)."""
    serve_s: float | None = None
    """view: stop serving after this many seconds (default: until Ctrl-C)."""
    rtol: float = 0.0
    """recompute: relative tolerance (0 = bit for bit)."""


def _view(args: ReplayArgs, rec) -> int:
    from app.backend.rerun_log.live import LiveServer
    from app.backend.rerun_log.replay_view import relog

    cfg = RerunLogConfig(video=args.video)
    if args.save is not None:
        n = relog(rec, cfg, save=args.save, live_uri=None)
        print(f"{args.save}: {n} steps of {rec.directory.name}")
        return 0
    live = LiveServer(args.viewer, cfg.application_id)
    print(f"Rerun viewer: {live.url}", flush=True)
    n = relog(rec, cfg, save=None, live_uri=live.uri)
    print(f"{n} steps logged; serving (Ctrl-C to stop)", flush=True)
    try:
        deadline = None if args.serve_s is None else time.monotonic() + args.serve_s
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        live.close()
    return 0


def main(argv: list[str]) -> int:
    """Run ``ddpmi replay``."""
    args = parse(ReplayArgs, argv, "ddpmi replay", __doc__)
    from app.backend.recording.reader import load_recording

    try:
        rec = load_recording(args.directory)
        for problem in rec.problems:
            print(f"ddpmi replay: warning: {problem}", file=sys.stderr)
        if args.mode == "view":
            return _view(args, rec)
        if args.mode == "recompute":
            from app.backend.recording.recompute import main_recompute

            return main_recompute(rec, rtol=args.rtol)
        from app.backend.recording.rerun_sim import main_rerun_sim

        return main_rerun_sim(rec)
    except RecordingError as exc:
        print(f"ddpmi replay: {exc}", file=sys.stderr)
        return 2
