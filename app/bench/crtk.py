"""``ddpmi bench crtk --json``: command -> feedback round trip through each CRTK transport.

Starts an in-process ROS master and ``ddpmi dvrk-sim`` (kinematic physics by default, so that
the transport and not MuJoCo is measured; 100 Hz ``setpoint_js`` as on the dVRK) in its own
process with an embedded rosbridge server, then per transport streams ``servo_jp`` through
:class:`~app.backend.crtk.CrtkArm` at ``--rate-hz`` and times each command from the publish
to the arrival of the ``setpoint_js`` that carries it. The round trip includes the wait for
the simulated PSM's next 100 Hz publication (0-10 ms), as on a real dVRK.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from typing import Literal

import numpy as np

from app.bench.output import finish


@dataclasses.dataclass(frozen=True)
class BenchCrtkArgs:
    """Round trip of servo_jp -> setpoint_js per transport against the simulated PSM."""

    n: int = 300
    """Commands per transport."""
    rate_hz: float = 50.0
    """Command rate, Hz."""
    transports: tuple[Literal["ros1", "rosbridge"], ...] = ("ros1", "rosbridge")
    """Transports to measure."""
    physics: Literal["kinematic", "mujoco"] = "kinematic"
    """Physics behind the simulated PSM."""
    json: bool = False
    """Print one JSON object."""


def _start_sim(env: dict[str, str], physics: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "dvrk-sim",
            "--physics",
            physics,
            "--rosbridge-port",
            "0",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    url = ""
    assert proc.stdout is not None
    for line in proc.stdout:
        if "rosbridge ws://" in line:
            url = line.split("rosbridge ")[1].strip()
        if line.strip() == "dvrk-sim: ready":
            return proc, url
    raise RuntimeError(
        f"dvrk-sim exited with {proc.wait()}: {proc.stderr.read() if proc.stderr else ''}"
    )


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms, float)
    if a.size == 0:
        return {}
    return {
        k: round(float(v), 3)
        for k, v in (
            ("median", np.median(a)),
            ("p95", np.percentile(a, 95)),
            ("p99", np.percentile(a, 99)),
            ("max", a.max()),
        )
    }


def measure(arm, n: int, rate_hz: float, timeout_s: float = 0.5) -> dict[str, object]:  # noqa: ANN001
    """Stream ``n`` distinct small steps; time each to its ``setpoint_js`` echo."""
    arm.enable()
    arm.home()
    base = arm.setpoint_js().position.copy()
    period = 1.0 / rate_hz
    rtt, lost, held = [], 0, 0
    for k in range(n):
        t_next = time.monotonic() + period
        q = base.copy()
        q[k % len(q)] += 0.004 * (1 if (k // len(q)) % 2 == 0 else -1)
        before = arm.counters["sent"]
        t0 = time.monotonic()
        arm.servo_jp(q)
        if arm.counters["sent"] == before:
            held += 1
        else:
            want = arm.map.to_joints(q, arm.setpoint_js_full().position)
            while True:
                sp = arm.setpoint_js_full()
                if sp.received_s >= t0 and np.allclose(sp.position, want, atol=1e-9):
                    rtt.append((sp.received_s - t0) * 1e3)
                    break
                if time.monotonic() - t0 > timeout_s:
                    lost += 1
                    break
                time.sleep(0.0002)
        time.sleep(max(0.0, t_next - time.monotonic()))
    return {
        "rtt_ms": _stats(rtt),
        "n": n,
        "echoed": len(rtt),
        "lost": lost,
        "held": held,
        "measured_js_hz": _rate(arm),
    }


def _rate(arm) -> float:  # noqa: ANN001
    """measured_js messages received in a 1 s window, Hz."""
    count, t_end, last = 0, time.monotonic() + 1.0, arm.measured_js_full().received_s
    while time.monotonic() < t_end:
        now = arm.measured_js_full().received_s
        if now != last:
            count, last = count + 1, now
        time.sleep(0.0005)
    return float(count)


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a table or (``--json``) one JSON object."""
    from app.backend.cli.args import parse
    from app.backend.crtk.config import CrtkConfig
    from app.backend.crtk.crtk_arm import CrtkArm
    from app.backend.crtk.simulated.master import LocalMaster

    args = parse(BenchCrtkArgs, argv, "ddpmi bench crtk")
    master = LocalMaster().start()
    proc, url = _start_sim({**os.environ, **master.env}, args.physics)
    out: dict[str, object] = {
        "rate_hz": args.rate_hz,
        "physics": args.physics,
        "psm_rate_hz": 100.0,
        "method": "servo_jp publish -> setpoint_js carrying it",
        "transports": {},
    }
    try:
        for kind in args.transports:
            cfg = CrtkConfig(transport=kind, rosbridge_url=url, ros_master_uri=master.uri)
            arm = CrtkArm(cfg)
            try:
                out["transports"][kind] = measure(arm, args.n, args.rate_hz)  # type: ignore[index]
            finally:
                arm.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        master.stop()
    return finish(out, args.json, _print)


def _print(out: dict) -> None:
    for kind, r in out["transports"].items():
        print(f"{kind:10s} {r}")
