"""The ``ddpmi`` command-line entry point.

Each subcommand lives in its own module and is imported only when it runs, so that
``ddpmi run`` does not pay for the GUI's imports. A subcommand is a function
``main(argv: list[str]) -> int`` that parses its own arguments (with tyro).
"""

from __future__ import annotations

import contextlib
import importlib
import re
import sys
import traceback
from collections.abc import Callable
from typing import Any, TextIO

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
    if "--json" in rest:
        return run_json(func, rest)
    return int(func(rest) or 0)


class _Watched:
    """A text stream that forwards to ``target`` and notes what passed through it (every
    other attribute, e.g. ``encoding``, is the target's, so writers format as before)."""

    def __init__(self, target: TextIO, keep_chars: int = 0) -> None:
        self.target, self.keep_chars = target, keep_chars
        self.wrote = False
        self.tail = ""

    def write(self, text: str) -> int:
        self.wrote = self.wrote or bool(text)
        if self.keep_chars:
            self.tail = (self.tail + text)[-self.keep_chars :]
        return self.target.write(text)

    def flush(self) -> None:
        self.target.flush()

    def fileno(self) -> int:
        return self.target.fileno()

    def isatty(self) -> bool:
        return self.target.isatty()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.target, name)


_FRAME = re.compile(r"[\u2500-\u257f]+|[-=+|]{3,}|^[|+]|[|+]$")
"""The frame tyro draws round its errors (box-drawing characters, or ASCII ones when stderr
is not a terminal)."""


def error_message(stderr_text: str, last_lines: int = 6) -> str:
    """What a failed command said last on stderr (progress lines before it are not the
    error), as one line without tyro's frame."""
    lines = (_FRAME.sub(" ", line.strip()).strip() for line in stderr_text.splitlines())
    said = [line for line in lines if line][-last_lines:]
    return " ".join(said) or "failed without a message"


def run_json(func: Callable[[list[str]], int | None], argv: list[str]) -> int:
    """Run a ``--json`` command so that stdout holds exactly one JSON object, also when it
    fails: a command that exits non-zero without printing one (bad arguments: exit 2 with a
    message on stderr; an unexpected exception: exit 1 with its traceback) gets
    ``{"error": <what it said on stderr>, "exit_code": <code>}``."""
    out, err = _Watched(sys.stdout), _Watched(sys.stderr, keep_chars=4000)
    code: int
    message: str | None = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = int(func(argv) or 0)
        except SystemExit as exc:  # tyro on bad arguments, or a command's own exit
            if exc.code is None or isinstance(exc.code, int):
                code = int(exc.code or 0)
            else:
                print(exc.code, file=sys.stderr)
                code = 2
        except Exception as exc:  # a bug: its traceback on stderr, still one object on stdout
            traceback.print_exc()
            code, message = 1, f"{type(exc).__name__}: {exc}"
    if code != 0 and not out.wrote:
        from app.backend.cli import json_out

        error = message or error_message(err.tail)
        print(json_out.dumps({"error": error, "exit_code": code}))
    return code


if __name__ == "__main__":
    sys.exit(main())
