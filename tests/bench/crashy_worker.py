"""Worker functions for the executor tests (importable by name in spawned processes and Ray)."""

from __future__ import annotations

import os

from app.bench.battery_exec import crashed_row


def die_on_seed_1(spec):
    """Kill the worker process outright for seed 1 (as a segfault would); else a stub row."""
    if spec.seed == 1:
        os._exit(3)
    row = crashed_row(spec, "")
    row.update(error=None, converged=True, steps=10 + spec.seed)
    return row
