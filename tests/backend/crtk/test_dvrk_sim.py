"""``ddpmi dvrk-sim`` as a separate process: ROS 1 and rosbridge clients, and its errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from app.backend.crtk.config import CrtkConfig
from app.backend.crtk.crtk_arm import CrtkArm

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def start_sim(env: dict[str, str], *args: str) -> tuple[subprocess.Popen, dict[str, str]]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "dvrk-sim", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    info: dict[str, str] = {}
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"dvrk-sim exited: {proc.wait()} {proc.stderr.read()}")
        if "rosbridge ws://" in line:
            info["rosbridge"] = line.split("rosbridge ")[1].strip()
        if line.strip() == "dvrk-sim: ready":
            return proc, info
    proc.kill()
    raise AssertionError("dvrk-sim did not become ready")


def stop_sim(proc: subprocess.Popen) -> int:
    proc.terminate()
    return proc.wait(timeout=10)


def test_kinematic_sim_over_both_transports(ros_master, arm_ns) -> None:
    env = {**os.environ, **ros_master.env}
    proc, info = start_sim(env, "--physics", "kinematic", "--arm", arm_ns, "--rosbridge-port", "0")
    try:
        ros1 = CrtkArm(CrtkConfig(arm=arm_ns))
        bridged = CrtkArm(
            CrtkConfig(arm=arm_ns, transport="rosbridge", rosbridge_url=info["rosbridge"])
        )
        try:
            ros1.enable()
            ros1.home()
            deadline = time.monotonic() + 60  # held commands (stale feedback) do not count
            while ros1.counters["sent"] < 25:
                assert time.monotonic() < deadline, ros1.counters
                ros1.servo_jp(np.array([0.3, 0.1, 0.2]))
                time.sleep(0.02)
            deadline = time.monotonic() + 30
            while not np.allclose(bridged.measured_js().position, [0.3, 0.1, 0.2], atol=1e-3):
                assert time.monotonic() < deadline, bridged.measured_js()
                time.sleep(0.01)
            assert bridged.operating_state().ready
            smoke = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "app.backend.crtk.smoke",
                    "--arm",
                    arm_ns,
                    "--duration-s",
                    "0.5",
                    "--json",
                    "--transport",
                    "rosbridge",
                    "--rosbridge-url",
                    info["rosbridge"],
                ],
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            report = json.loads(smoke.stdout)
            assert smoke.returncode == 0 and report["ok"], report
            assert (
                "ENABLED, homed=True"
                in {c["name"]: c["detail"] for c in report["checks"]}["operating_state"]
            )
        finally:
            ros1.close()
            bridged.close()
    finally:
        assert stop_sim(proc) == 0


def test_without_a_master_it_says_how_to_start_one(tmp_path) -> None:
    env = {**os.environ, "ROS_MASTER_URI": "http://127.0.0.1:9", "ROS_HOME": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-m", "app.cli", "dvrk-sim", "--physics", "kinematic"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2
    assert "rosmaster --core -p 9" in out.stderr
