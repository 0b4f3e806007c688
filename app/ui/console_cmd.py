"""``ddpmi console``: the browser console, the API and the Rerun viewer in one process.

Prints the URLs (the ports actually bound) and runs until Ctrl-C or SIGTERM, then shuts
everything down in order: the arm is held and the recording's files are closed.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
from typing import Any

from app.backend.cli.args import parse
from app.ui.config import ConsoleConfig
from app.ui.launch import ConsoleApp


def _banner(urls: Any, cfg: ConsoleConfig) -> str:
    lines = [
        "ddpmi console",
        f"  GUI    {urls.gui}",
        f"  API    {urls.api}  (docs: {urls.docs})",
        "         token: "
        + (
            f"{urls.token}  (header 'Authorization: token …')" if urls.token else "none (--no-auth)"
        ),
        f"  Rerun  {urls.rerun or urls.rerun_note}",
        f"  robot {cfg.robot}, scene {cfg.scene}, arm {cfg.arm}, feedback {cfg.feedback}, "
        f"camera {cfg.camera}, tracker {cfg.tracker}, method {cfg.method}, "
        f"recordings {cfg.recordings if cfg.record else 'off'}",
        "  Ctrl-C to stop.",
    ]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Entry point of ``ddpmi console``."""
    cfg = parse(ConsoleConfig, argv, "ddpmi console")
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    stop = threading.Event()
    previous = {}

    def on_signal(signum: int, _frame: Any) -> None:
        if stop.is_set():  # a second Ctrl-C: give up waiting
            sys.exit(128 + signum)
        print(f"\n{signal.Signals(signum).name}: shutting down …", file=sys.stderr)
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, on_signal)
    app = ConsoleApp(cfg)
    try:
        try:
            urls = app.start()
        except (ValueError, RuntimeError, OSError) as exc:
            print(f"ddpmi console: {exc}", file=sys.stderr)
            return 2
        print(_banner(urls, cfg), flush=True)
        while not stop.wait(0.5):
            pass
        return 0
    finally:
        app.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        print("ddpmi console: stopped (arm held, recording closed).", file=sys.stderr)
