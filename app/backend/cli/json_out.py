"""Every ``--json`` output: exactly one strict JSON object on stdout, also when the command fails.

Python's :func:`json.dumps` writes ``NaN`` and ``Infinity`` for non-finite floats, which
the JSON standard does not have (``jq``, JavaScript's ``JSON.parse`` and most other
readers reject them). A measurement that does not exist (no frames tracked, no step
converged) is written as ``null`` instead. A command that fails without printing its result
(bad arguments, a missing file: exit 2 with a message on stderr) prints
``{"error": ..., "exit_code": ...}`` (:func:`run_json`).
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import sys
import traceback
from collections.abc import Callable
from typing import Any, TextIO


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float, at any depth of dicts, lists and tuples, None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of ``value`` with non-finite floats as null (``allow_nan=False``)."""
    default = kwargs.pop("default", None)

    def encode(obj: Any) -> Any:  # numpy scalars and other objects: through ``default``
        out = default(obj) if default is not None else _plain(obj)
        return finite_or_none(out)

    return json.dumps(finite_or_none(value), allow_nan=False, default=encode, **kwargs)


def _plain(obj: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (else a TypeError, as json's)."""
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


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
        error = message or error_message(err.tail)
        print(dumps({"error": error, "exit_code": code}))
    return code


def entry(func: Callable[[list[str]], int | None], argv: list[str]) -> int:
    """A command's exit code: through :func:`run_json` when ``argv`` asks for ``--json``."""
    return run_json(func, argv) if "--json" in argv else int(func(argv) or 0)
