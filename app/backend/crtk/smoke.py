"""Read-only smoke test of a dVRK arm before any motion: ``python -m app.backend.crtk.smoke``.

Subscribes (never advertises or publishes) to the arm's ``measured_js``, ``setpoint_js``,
``operating_state``, ``error`` and ``warning`` for a few seconds and checks: the topics exist;
the joint names match the joint map (and which dVRK naming style is used); the rates; valid,
increasing stamps; positions inside the map's limits; setpoint and measured within the
tracking margin; the operating state. Prints one line per check (or ``--json``); exit code 0
when no check failed, 1 otherwise, 2 when the transport cannot connect.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from typing import Any, Literal, NamedTuple

import numpy as np

from app.backend.cli import json_out
from app.backend.crtk import transport as tp
from app.backend.crtk.config import CrtkConnection
from app.backend.crtk.jointmap import JointMap, load_joint_map
from app.backend.crtk.msgconv import stamp_from_dict


@dataclasses.dataclass(frozen=True)
class SmokeArgs(CrtkConnection):
    """Read-only checks of a dVRK arm's CRTK topics (nothing is ever published)."""

    joint_map: str = "snake5mm"
    """Joint map the arm's joints must match."""
    operating_state_type: str = "crtk_msgs/OperatingState"
    """``crtk_msgs/operating_state`` before crtk_msgs 1.1.0."""
    duration_s: float = 2.0
    """How long to listen, s."""
    min_rate_hz: float = 50.0
    """Lowest acceptable measured_js / setpoint_js rate, Hz (the dVRK publishes 100 Hz)."""
    tracking_fraction: float = 0.5
    """Fail when |setpoint - measured| exceeds this fraction of a joint's tolerance."""
    json: bool = False
    """Print one JSON object instead of lines."""


class Check(NamedTuple):
    """One check's outcome."""

    name: str
    """What was checked (``"measured_js rate"``)."""
    status: Literal["pass", "warn", "fail"]
    """``fail`` makes the smoke test fail; ``warn`` is reported only."""
    detail: str
    """What was seen."""


class _Recorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.msgs: dict[str, list[tuple[float, dict[str, Any]]]] = {}

    def callback(self, key: str):  # noqa: ANN201 - a transport callback
        def on_message(msg: dict[str, Any]) -> None:
            with self.lock:
                self.msgs.setdefault(key, []).append((time.monotonic(), msg))

        return on_message

    def get(self, key: str) -> list[tuple[float, dict[str, Any]]]:
        with self.lock:
            return list(self.msgs.get(key, []))


def _joint_checks(
    key: str, msgs: list[tuple[float, dict[str, Any]]], jm: JointMap, min_rate: float
) -> list[Check]:
    if not msgs:
        return [
            Check(
                f"{key} received", "fail", "no message: wrong namespace, or the arm is not running"
            )
        ]
    out = [Check(f"{key} received", "pass", f"{len(msgs)} messages")]
    names = tuple(msgs[-1][1].get("name", ()))
    style = next((s for s in ("plain", "outer") if names == jm.names(s)), None)  # type: ignore[arg-type]
    if style is None:
        out.append(
            Check(
                f"{key} joint names",
                "fail",
                f"{list(names)}; the map expects {list(jm.names())} or {list(jm.names('outer'))}",
            )
        )
    else:
        dvrk = "2.3 or later" if style == "plain" else "2.0-2.2 (outer_*)"
        out.append(Check(f"{key} joint names", "pass", f"{len(names)} joints, dVRK {dvrk} naming"))
    span = msgs[-1][0] - msgs[0][0]
    rate = (len(msgs) - 1) / span if span > 0 else 0.0
    out.append(
        Check(
            f"{key} rate",
            "pass" if rate >= min_rate else "fail",
            f"{rate:.1f} Hz (min {min_rate:g})",
        )
    )
    stamps = np.array([stamp_from_dict(m.get("header", {}).get("stamp", 0)) for _, m in msgs])
    if np.any(stamps == 0):
        out.append(
            Check(
                f"{key} stamps",
                "fail",
                f"{int(np.sum(stamps == 0))} messages with stamp 0 (invalid data)",
            )
        )
    elif np.any(np.diff(stamps) <= 0):
        out.append(Check(f"{key} stamps", "warn", "stamps not strictly increasing"))
    else:
        offset = time.time() - stamps[-1]
        level = "pass" if abs(offset) < 0.5 else "warn"
        out.append(
            Check(
                f"{key} stamps",
                level,
                f"valid, increasing; newest {offset * 1e3:+.0f} ms from this clock",
            )
        )
    if style is not None:
        q = np.asarray(msgs[-1][1].get("position", ()), float)
        outside = [
            n
            for n, v, lo, hi in zip(jm.names(), q, jm.lower, jm.upper, strict=True)
            if not lo <= v <= hi
        ]
        out.append(
            Check(
                f"{key} within limits",
                "warn" if outside else "pass",
                f"outside: {outside}" if outside else "all joints inside the joint map's limits",
            )
        )
    return out


def run_checks(transport: tp.Transport, args: SmokeArgs) -> list[Check]:
    """Listen for ``args.duration_s`` on ``transport`` and return the checks (read-only)."""
    jm = load_joint_map(args.joint_map)
    ns = args.namespace
    rec = _Recorder()
    subs = [
        transport.subscribe(
            f"{ns}/measured_js", tp.JOINT_STATE, rec.callback("measured_js"), queue_length=0
        ),
        transport.subscribe(
            f"{ns}/setpoint_js", tp.JOINT_STATE, rec.callback("setpoint_js"), queue_length=0
        ),
        transport.subscribe(
            f"{ns}/operating_state",
            args.operating_state_type,
            rec.callback("state"),
            queue_length=0,
        ),
        transport.subscribe(f"{ns}/error", tp.STRING, rec.callback("error"), queue_length=0),
        transport.subscribe(f"{ns}/warning", tp.STRING, rec.callback("warning"), queue_length=0),
    ]
    time.sleep(args.duration_s)
    for sub in subs:
        sub.close()
    checks = _joint_checks("measured_js", rec.get("measured_js"), jm, args.min_rate_hz)
    checks += _joint_checks("setpoint_js", rec.get("setpoint_js"), jm, args.min_rate_hz)
    m, s = rec.get("measured_js"), rec.get("setpoint_js")
    if m and s and len(m[-1][1]["position"]) == len(s[-1][1]["position"]) == len(jm.joints):
        gap = np.abs(np.asarray(s[-1][1]["position"]) - np.asarray(m[-1][1]["position"]))
        bad = [
            n
            for n, g, t in zip(jm.names(), gap, jm.tolerance, strict=True)
            if g > args.tracking_fraction * t
        ]
        checks.append(
            Check(
                "setpoint - measured",
                "fail" if bad else "pass",
                f"beyond {args.tracking_fraction:g} x tolerance: {bad}"
                if bad
                else f"max {float(np.max(gap)):.4g} (within {args.tracking_fraction:g} x tolerance)",
            )
        )
    states = rec.get("state")
    if not states:
        checks.append(
            Check(
                "operating_state",
                "fail",
                f"none received (latched topic; type {args.operating_state_type}?)",
            )
        )
    else:
        st = states[-1][1]
        level = "warn" if str(st.get("state")).upper() == "FAULT" else "pass"
        checks.append(
            Check(
                "operating_state",
                level,
                f"{st.get('state')}, homed={st.get('is_homed')}, busy={st.get('is_busy')}",
            )
        )
    for key in ("error", "warning"):
        texts = [str(msg.get("data")) for _, msg in rec.get(key)]
        checks.append(
            Check(
                f"{key} messages",
                "warn" if texts and key == "error" else "pass",
                "; ".join(texts[-5:]) if texts else "none",
            )
        )
    return checks


def main(argv: list[str] | None = None) -> int:
    """Entry point (see the module docstring)."""
    from app.backend.cli.args import parse
    from app.backend.crtk._rospy import RosUnavailable

    args = parse(SmokeArgs, argv, "python -m app.backend.crtk.smoke")
    try:
        transport = args.open_transport()
    except RosUnavailable as exc:
        print(f"smoke: {exc}", file=sys.stderr)
        return 2
    try:
        checks = run_checks(transport, args)
    finally:
        transport.close()
    failed = any(c.status == "fail" for c in checks)
    if args.json:
        print(
            json_out.dumps(
                {
                    "arm": args.arm,
                    "ok": not failed,
                    "checks": [c._asdict() for c in checks],
                }
            )
        )
    else:
        for c in checks:
            print(f"[{c.status.upper():4}] {c.name}: {c.detail}")
        print(
            "smoke: OK, nothing was published"
            if not failed
            else "smoke: FAILED (nothing was published)"
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(json_out.entry(main, sys.argv[1:]))
