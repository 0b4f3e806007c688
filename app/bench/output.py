"""How every ``ddpmi bench`` command ends: one JSON object on stdout with ``--json``, else lines
for a reader (figures and progress go to stderr in the benchmarks themselves)."""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Sequence
from typing import Any

from app.backend.cli import json_out


def finish(result: Any, as_json: bool, human: Callable[[Any], None], **dumps: Any) -> int:
    """Print ``result`` as one JSON object (``as_json``) or through ``human``; exit code 0."""
    if as_json:
        print(json_out.dumps(result, **dumps))
    else:
        human(result)
    return 0


def print_fields(result: dict[str, Any], width: int, skip: Sequence[str] = ()) -> None:
    """``key: value`` lines, keys right-aligned to ``width``."""
    for k, v in result.items():
        if k not in skip:
            print(f"{k:>{width}}: {v}")


def finish_report(report: pathlib.Path, rows: Sequence[dict[str, Any]], as_json: bool) -> int:
    """The end of a benchmark that writes a report: its path and how many runs (and errors)."""
    errors = sum(1 for r in rows if r.get("error"))
    summary = {"report": str(report), "runs": len(rows), "errors": errors}
    return finish(summary, as_json, lambda _: print(report))
