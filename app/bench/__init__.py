"""``ddpmi bench <name>``: benchmarks that print figures (never timed assertions in tests).

Each benchmark is a module in this package with ``main(argv) -> int``.
"""

from __future__ import annotations

import importlib
import sys

#: benchmark -> (module, one-line help)
BENCHES: dict[str, tuple[str, str]] = {
    "step": ("app.bench.step", "one controller step per QP backend"),
    "sim": ("app.bench.sim", "physics RTF, render, tracking and closed-loop rates"),
    "record": ("app.bench.record", "logging cost on the control thread and recording size"),
    "gui": ("app.bench.gui", "click-to-command latency and image rate in a browser"),
    "crtk": ("app.bench.crtk", "command -> feedback round trip per CRTK transport"),
    "battery": ("app.bench.battery", "the paper's experiments x methods x seeds, with a report"),
    "soak": ("app.bench.soak", "long lockstep session: memory growth and loop-rate decay"),
    "perf": ("app.bench.perf", "one summary of every performance figure"),
    "beyond": ("app.bench.goal_variants", "S-shape/mixed goals, EM/FBG sensors, moving targets"),
    "track": ("app.bench.track", "LK tracking error, losses and cost on the bare-metal sim"),
    "phases": ("app.bench.phases", "contact detection: log the detector inputs, replay offline"),
    "reach": ("app.bench.reach", "time to target: click -> CONVERGED in the real-time console"),
    "rerun": ("app.bench.rerun_lag", "how far the live Rerun web viewer is behind the engine"),
}


def main(argv: list[str]) -> int:
    """Dispatch ``ddpmi bench <name> ...``."""
    if not argv or argv[0] in ("-h", "--help"):
        width = max(len(k) for k in BENCHES)
        print("usage: ddpmi bench <name> [options]\n\nbenchmarks:")
        for name, (_, help_) in BENCHES.items():
            print(f"  {name:<{width}}  {help_}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in BENCHES:
        print(
            f"ddpmi bench: unknown benchmark {name!r}; one of {', '.join(BENCHES)}", file=sys.stderr
        )
        return 2
    from app.bench.needs import missing

    why = missing(name) if not {"-h", "--help"} & set(rest) else None
    if why is not None:
        print(why, file=sys.stderr)
        return 2
    return int(importlib.import_module(BENCHES[name][0]).main(rest) or 0)
