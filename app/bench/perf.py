"""``ddpmi bench perf``: one summary of every performance figure the other benchmarks print.

It runs ``ddpmi bench step|sim|record|gui|crtk --json`` as subprocesses (one at a time, so
they do not disturb each other's timings), keeps each one's JSON object, and picks the
headline figures into ``summary``. A benchmark that is missing, fails or prints no JSON is
reported as such (``{"status": "missing" | "failed" | "timeout", "detail": ...}``) and the
others still run. ``--json`` prints one object:
``{"machine", "benches": {name: {"status", "wall_s", "result" | "detail"}}, "summary"}``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
import time
from typing import Any

from app.backend.cli import json_out
from app.backend.cli.args import parse

#: benchmark -> extra arguments for a representative but short run
BENCHES: dict[str, tuple[str, ...]] = {
    "step": (),
    "sim": (),
    "record": (),
    "gui": (),
    "crtk": (),
}

#: summary key -> (benchmark, path into its JSON, unit)
HEADLINES: dict[str, tuple[str, tuple[str, ...], str]] = {
    "controller_step_us": ("step", ("default_case", "median_us"), "µs"),
    "physics_rtf": ("sim", ("physics_rtf",), "x real time"),
    "render_ms": ("sim", ("render_ms",), "ms"),
    "track_ms": ("sim", ("track_ms",), "ms"),
    "headless_steps_per_s": ("sim", ("headless_steps_per_s",), "steps/s"),
    "rendered_steps_per_s": ("sim", ("rendered_steps_per_s",), "steps/s"),
    "log_ms_per_step": ("record", ("log_ms_per_step",), "ms"),
    "recording_mb_per_min": ("record", ("mb_per_min",), "MB/min"),
    "click_to_command_ms_p95": ("gui", ("click_to_command_ms_p95",), "ms"),
    "image_hz": ("gui", ("image_hz",), "Hz"),
    "crtk_round_trip": ("crtk", (), "ms"),
}


@dataclasses.dataclass(frozen=True)
class PerfConfig:
    """Options of ``ddpmi bench perf``."""

    json: bool = False
    """Print one JSON object (otherwise a table)."""
    only: tuple[str, ...] = ()
    """Run only these benchmarks (default: all of step, sim, record, gui, crtk)."""
    timeout_s: float = 900.0
    """Give up on one benchmark after this long, s."""
    markdown: bool = False
    """Print the performance summary as a markdown table instead (``--from-json`` reuses a saved object)."""
    from_json: str | None = None
    """Read a saved ``--json`` object from this file instead of running the benchmarks."""


def run_bench(name: str, timeout_s: float) -> dict[str, Any]:
    """Run ``ddpmi bench <name> --json`` in a subprocess; the parsed object or a status."""
    from app.bench import BENCHES as REGISTRY

    module = REGISTRY.get(name, (None,))[0]
    if module is None or importlib.util.find_spec(module) is None:
        return {"status": "missing", "detail": f"module {module or name!r} does not exist"}
    cmd = [sys.executable, "-m", "app.cli", "bench", name, "--json", *BENCHES.get(name, ())]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "detail": f"no result within {timeout_s:g} s"}
    wall = round(time.perf_counter() - t0, 2)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return {
            "status": "failed",
            "wall_s": wall,
            "detail": f"exit {proc.returncode}: {' | '.join(tail)}"[:600],
        }
    result = _last_json(proc.stdout)
    if result is None:
        return {"status": "failed", "wall_s": wall, "detail": "printed no JSON object"}
    return {"status": "ok", "wall_s": wall, "result": result}


def _last_json(text: str) -> dict | None:
    """The last line of ``text`` that parses as a JSON object (benches print one)."""
    for line in reversed(text.strip().splitlines()):
        try:
            obj = json.loads(line)
        except ValueError:
            continue
        if isinstance(obj, dict):
            return obj
    try:
        obj = json.loads(text)
    except ValueError:
        return None
    return obj if isinstance(obj, dict) else None


def _dig(obj: Any, path: tuple[str, ...]) -> Any:
    for key in path:
        if not isinstance(obj, dict) or key not in obj:
            return None
        obj = obj[key]
    return obj


def _step_default(result: dict) -> dict | None:
    """The step bench's case with the default backend and the largest N (the paper's 2x3)."""
    cases = [
        c for c in result.get("cases", []) if c.get("backend") == result.get("default_backend")
    ]
    return min(cases, key=lambda c: (c.get("N", 0), c.get("n", 0))) if cases else None


def summarize(benches: dict[str, dict]) -> dict[str, Any]:
    """Headline figures, ``{key: {"value", "unit", "from"}}``; None where a bench is missing."""
    out: dict[str, Any] = {}
    for key, (bench, path, unit) in HEADLINES.items():
        entry = benches.get(bench, {})
        result = entry.get("result")
        if result is None:
            value = None
        elif bench == "step":
            value = _dig({"default_case": _step_default(result)}, path)
        elif not path:  # the whole object (transport -> figures)
            value = result
        else:
            value = _dig(result, path)
        out[key] = {
            "value": value,
            "unit": unit,
            "from": f"ddpmi bench {bench}",
            "status": entry.get("status", "not run"),
        }
    return out


def main(argv: list[str]) -> int:
    """Run the benchmarks and print the summary."""
    cfg = parse(PerfConfig, argv, "ddpmi bench perf", __doc__)
    from app.bench.step import _machine

    names = cfg.only or tuple(BENCHES)
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        print(
            f"ddpmi bench perf: unknown benchmark(s) {unknown}; one of {list(BENCHES)}",
            file=sys.stderr,
        )
        return 2
    if cfg.from_json:
        with open(cfg.from_json, encoding="utf-8") as f:
            out = json.load(f)
    else:
        benches = {}
        from app.bench.progress import track

        for name in track(names, "perf", unit="bench"):
            benches[name] = run_bench(name, cfg.timeout_s)
        out = {"machine": _machine(), "benches": benches, "summary": summarize(benches)}
    if cfg.markdown:
        from app.bench.perf_table import markdown_table

        print(markdown_table(out))
    elif cfg.json:
        print(json_out.dumps(out, default=str))
    else:
        for key, v in out["summary"].items():
            value = v["value"] if not isinstance(v["value"], dict) else json.dumps(v["value"])
            print(f"{key:<26} {value!s:<30} {v['unit']:<12} {v['from']} ({v['status']})")
    return 0
