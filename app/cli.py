"""The ``ddpmi`` command-line entry point.

Each subcommand lives in its own module and is imported only when it runs, so that
``ddpmi run`` does not pay for the GUI's imports. A subcommand is a function
``main(argv: list[str]) -> int`` that parses its own arguments (with tyro).
"""

from __future__ import annotations

import importlib
import sys

from app.backend.cli import json_out

#: subcommand -> ("module", "function", one-line help)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "console": ("app.ui.console_cmd", "main", "open the browser console (GUI + API + Rerun)"),
    "run": ("app.backend.cli.run", "main", "one headless session; prints a JSON result"),
    "bench": (
        "app.bench",
        "main",
        "benchmarks: step, sim, record, gui, crtk, battery, soak, perf, beyond, phases, reach",
    ),
    "replay": ("app.backend.cli.replay", "main", "replay a recording: view, recompute, rerun-sim"),
    "export": ("app.backend.cli.export", "main", "export a recording's per-step table"),
    "dvrk-sim": (
        "app.backend.crtk.simulated.dvrk_sim",
        "main",
        "a simulated dVRK PSM on ROS 1 (CRTK topics)",
    ),
}


def version() -> str:
    """The installed package's version (its metadata), or "unknown" when run uninstalled."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("ddpmi-console")
    except PackageNotFoundError:
        return "unknown"


def _usage() -> str:
    width = max(len(k) for k in COMMANDS)
    lines = ["usage: ddpmi [--version] <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in COMMANDS.items()]
    lines += ["", "Run 'ddpmi <command> --help' for a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``ddpmi <command> ...`` to the command's module."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    if args[0] in ("-V", "--version", "version"):
        print(f"ddpmi {version()}")
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"ddpmi: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module_name, func_name, _ = COMMANDS[name]
    func = getattr(importlib.import_module(module_name), func_name)
    return json_out.entry(func, rest)


if __name__ == "__main__":
    sys.exit(main())
