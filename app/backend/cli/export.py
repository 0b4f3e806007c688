"""``ddpmi export DIR --format parquet|csv [--out PATH]``: a recording's per-step table.

One row per control step: step, time, θ, θ_ref, θ_cmd, Δθ, Γ, Γd, e, EDE, YMM, Ĵ, phase,
state, contact truth, tracked points (see ``app.backend.recording.table``). Floats are
written exactly (Parquet float64; CSV with the shortest round-trip repr), so
:func:`read_table` gives back the same table.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated, Literal

import pandas as pd
import tyro

from app.backend.cli.args import parse
from app.backend.recording.errors import RecordingError


@dataclasses.dataclass(frozen=True)
class ExportArgs:
    """Export a recording's per-step table."""

    directory: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="DIR")]
    """Recording folder (holds manifest.json and session.mcap)."""
    format: Literal["parquet", "csv"] = "parquet"
    """Output format."""
    out: Path | None = None
    """Output file (default: DIR/steps.parquet or DIR/steps.csv)."""


def write_table(df: pd.DataFrame, path: Path, fmt: str) -> None:
    """Write ``df`` as Parquet or CSV (exact floats)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        df.to_parquet(path, index=False)
    else:
        df.to_csv(path, index=False)


def read_table(path: str | Path) -> pd.DataFrame:
    """Read an exported table back with its dtypes (the inverse of the export)."""
    from app.backend.recording.table import coerce

    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p} does not exist")
    if p.suffix == ".parquet":
        df = pd.read_parquet(p)
    else:
        # pandas >= 3 parses floats round-trip by default (and deprecates the option)
        exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
        df = pd.read_csv(p, keep_default_na=True, **exact)
    return coerce(df)


def main(argv: list[str]) -> int:
    """Run ``ddpmi export``; exit code 0, or 2 with a message naming what is wrong."""
    args = parse(ExportArgs, argv, "ddpmi export", __doc__)
    from app.backend.recording.reader import load_recording

    try:
        rec = load_recording(args.directory)
    except RecordingError as exc:
        print(f"ddpmi export: {exc}", file=sys.stderr)
        return 2
    for problem in rec.problems:
        print(f"ddpmi export: warning: {problem}", file=sys.stderr)
    out = args.out or args.directory / f"steps.{args.format}"
    try:
        write_table(rec.steps, out, args.format)
    except OSError as exc:
        print(f"ddpmi export: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"{out}: {len(rec.steps)} steps, {rec.steps.shape[1]} columns")
    return 0
