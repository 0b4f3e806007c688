"""``ddpmi run --arm crtk`` converges against ``ddpmi dvrk-sim`` (MuJoCo), both as processes.

The simulated PSM runs its own master (``--start-master``) so that the default namespace
``PSM1`` and camera topic are isolated from every other test. The loop runs in real time at
15 Hz through the CRTK bridge (ROS 1), the rendered camera (JPEG topic) and the marker
tracker, as on a real dVRK; and once more on the simulator's ground-truth feature topic.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from app.backend.crtk.simulated.master import free_port

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


@pytest.fixture(scope="module")
def dvrk_sim(tmp_path_factory):
    uri = f"http://127.0.0.1:{free_port()}"
    env = {
        **os.environ,
        "ROS_MASTER_URI": uri,
        "ROS_IP": "127.0.0.1",
        "ROS_HOSTNAME": "127.0.0.1",
        "ROS_HOME": str(tmp_path_factory.mktemp("ros_home")),
    }
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "dvrk-sim",
            "--robot",
            "endowrist5",
            "--scene",
            "free",
            "--start-master",
            "--ros-master-uri",
            uri,
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    for line in proc.stdout:
        if line.strip() == "dvrk-sim: ready" or time.monotonic() > deadline:
            break
    assert proc.poll() is None, proc.stderr.read()
    yield env
    proc.terminate()
    assert proc.wait(timeout=15) == 0


@pytest.mark.parametrize("render", ["--render", "--no-render"])
def test_run_converges_through_the_bridge(dvrk_sim, render) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            "--method",
            "paper",
            "--arm",
            "crtk",
            "--robot",
            "endowrist5",
            "--scene",
            "free",
            "--target",
            "170,95",
            "--max-steps",
            "600",
            render,
            "--json",
        ],
        cwd=ROOT,
        env=dvrk_sim,
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["converged"], result
    assert result["final_ede_px"] <= result["eps_px"]
    assert result["fault"] is None
