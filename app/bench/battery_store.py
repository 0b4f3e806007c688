"""The battery's rows on disk as they arrive: ``rows.jsonl`` plus the traced runs' first
frames as PNG files, so that an interrupted battery keeps what it ran (``--resume`` runs
only the rest; ``--report-only`` rewrites the report from what is there)."""

from __future__ import annotations

import json
import pathlib
from typing import Any

import numpy as np

from app.bench.battery_specs import RunSpec


def spec_key(spec: RunSpec) -> str:
    """Identity of a run across invocations."""
    return f"{spec.group}|{spec.experiment}|{spec.label}|{spec.seed}|{int(spec.render)}"


def row_key(row: dict[str, Any]) -> str:
    """:func:`spec_key` of the spec a row came from."""
    return (
        f"{row['group']}|{row['experiment']}|{row['label']}|{row['seed']}|"
        f"{int(bool(row.get('render')))}"
    )


class RowStore:
    """Append-only row log in ``out/rows.jsonl`` with frames in ``out/frames/``."""

    def __init__(self, out: pathlib.Path, *, resume: bool) -> None:
        """Args:
        out: The report directory.
        resume: Keep the rows already logged there (else start a new log).
        """
        self.out = pathlib.Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.path = self.out / "rows.jsonl"
        self.frames = self.out / "frames"
        self.rows: list[dict[str, Any]] = []
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    self.rows.append(json.loads(line))
                except ValueError:  # a line cut short by a kill: that run runs again
                    continue
        else:
            self.path.write_text("")
        self.done = {row_key(r) for r in self.rows}

    def append(self, row: dict[str, Any]) -> None:
        """Log one row (its frame, if any, goes to a PNG file)."""
        row = dict(row)
        frame = row.pop("frame", None)
        if frame is not None:
            from PIL import Image

            self.frames.mkdir(exist_ok=True)
            name = row_key(row).replace("|", "_").replace("/", "-").replace(" ", "-") + ".png"
            Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(self.frames / name)
            row["frame_file"] = f"frames/{name}"
        with self.path.open("a") as f:
            f.write(json.dumps(row, default=str) + "\n")
        self.rows.append(row)
        self.done.add(row_key(row))

    def load(self) -> list[dict[str, Any]]:
        """Every row, with ``frame`` arrays restored for the figures."""
        from PIL import Image

        out = []
        for row in self.rows:
            row = dict(row)
            f = row.get("frame_file")
            if f and (self.out / f).exists():
                row["frame"] = np.asarray(Image.open(self.out / f).convert("RGB"))
            out.append(row)
        return out
