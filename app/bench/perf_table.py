"""The ``ddpmi bench perf`` object as the performance summary's markdown table (``--markdown``)."""

from __future__ import annotations

from typing import Any


def _get(obj: Any, *path: str) -> Any:
    for key in path:
        if not isinstance(obj, dict) or key not in obj:
            return None
        obj = obj[key]
    return obj


def _n(x: Any, digits: int = 1) -> str:
    return "–" if not isinstance(x, int | float) else f"{x:.{digits}f}"


def _status(benches: dict, name: str) -> str | None:
    entry = benches.get(name) or {}
    if entry.get("status") == "ok":
        return None
    detail = entry.get("detail") or ""
    return f"{entry.get('status', 'not run')}" + (f": {detail[:80]}" if detail else "")


def markdown_table(out: dict[str, Any]) -> str:
    """One row per headline figure; a bench that did not run says why."""
    b = out.get("benches", {})
    res = {k: (v or {}).get("result") or {} for k, v in b.items()}
    rows: list[tuple[str, str, str]] = []
    step = next(
        (
            c
            for c in res.get("step", {}).get("cases", [])
            if c.get("backend") == res["step"].get("default_backend")
        ),
        None,
    )
    rows.append(
        (
            "controller step (filter + Broyden + QP), N=2 n=3, median / p99",
            f"{_n(_get(step, 'median_us'))} / {_n(_get(step, 'p99_us'), 0)} µs",
            "step",
        )
    )
    rtf = [
        v
        for sc in (res.get("sim", {}).get("physics_rtf") or {}).values()
        for v in (sc.values() if isinstance(sc, dict) else [])
    ]
    rows.append(
        (
            "physics real-time factor (sim s per CPU s), min – max over scenes",
            f"{_n(min(rtf), 0)} – {_n(max(rtf), 0)} x" if rtf else "–",
            "sim",
        )
    )
    for res_ in ("320x240", "640x480"):
        r = _get(res.get("sim"), "render_ms", res_)
        rows.append(
            (
                f"render {res_}, min / median wall / median CPU",
                f"{_n(_get(r, 'min'))} / {_n(_get(r, 'median'))} / {_n(_get(r, 'cpu_median'))} ms",
                "sim",
            )
        )
        t = _get(res.get("sim"), "track_ms", res_)
        rows.append((f"marker tracking {res_}, median", f"{_n(_get(t, 'median'), 2)} ms", "sim"))
    for kind in ("headless", "rendered"):
        wall = _get(res.get("sim"), f"{kind}_steps_per_s") or {}
        cpu = _get(res.get("sim"), f"{kind}_steps_per_cpu_s") or {}
        text = ", ".join(f"{k} {_n(v, 0)} ({_n(cpu.get(k), 0)} per CPU s)" for k, v in wall.items())
        rows.append((f"closed loop, {kind} (steps/s wall)", text or "–", "sim"))
    rec = res.get("record", {})
    rows.append(
        (
            "recording cost on the control thread, median / p99",
            f"{_n(rec.get('log_ms_per_step'), 3)} / {_n(rec.get('log_ms_p99'), 3)} ms",
            "record",
        )
    )
    rows.append(
        (
            "recording size (MCAP + rrd, 320x240 at 25 fps)",
            f"{_n(rec.get('mb_per_min'))} MB/min",
            "record",
        )
    )
    gui = res.get("gui", {})
    rows.append(
        ("click -> first command, p95", f"{_n(gui.get('click_to_command_ms_p95'))} ms", "gui")
    )
    rows.append(("image rate reaching the browser", f"{_n(gui.get('image_hz'))} Hz", "gui"))
    for name, t in (_get(res.get("crtk"), "transports") or {"ros1": None}).items():
        rows.append(
            (
                f"CRTK command -> feedback, {name}, median / p95",
                f"{_n(_get(t, 'rtt_ms', 'median'))} / {_n(_get(t, 'rtt_ms', 'p95'))} ms",
                "crtk",
            )
        )
    lines = [
        f"Machine: {out.get('machine', '?')}.",
        "",
        "| figure | value | from |",
        "|---|---|---|",
    ]
    for what, value, bench in rows:
        why = _status(b, bench)
        lines.append(f"| {what} | {why or value} | `ddpmi bench {bench}` |")
    return "\n".join(lines)
