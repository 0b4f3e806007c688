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


def dvrk_sim_process(tmp_path_factory, *extra: str):
    """Run ``ddpmi dvrk-sim`` (EndoWrist, free, its own master) until the test module ends;
    yields the environment that reaches it."""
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
            *extra,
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


@pytest.fixture(scope="module")
def dvrk_sim(tmp_path_factory):
    yield from dvrk_sim_process(tmp_path_factory)


@pytest.mark.parametrize("render", ["--render", "--no-render"])
def test_run_converges_through_the_bridge(dvrk_sim, render, tmp_path) -> None:
    record = ["--record", str(tmp_path / "rec")] if render == "--no-render" else []
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            "--method",
            "ddpmi",
            "--arm",
            "crtk",
            "--robot",
            "endowrist5",
            "--scene",
            "free",
            "--target",
            "170,95",
            "--max-steps",
            "1500",  # a budget, not a figure: a loaded machine lags the real-time link
            render,
            *record,
            "--json",
        ],
        cwd=ROOT,
        env=dvrk_sim,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["converged"], result
    assert result["final_ede_px"] <= result["eps_px"]
    assert result["fault"] is None
    if record:
        _check_recording(tmp_path / "rec", result)


def _check_recording(directory, result) -> None:
    """The recording holds the PSM's joints under the dVRK's names on /PSM1/*, the
    controller's inputs on /ddpmi/*_js, and one meaning of ``outcome.steps``."""
    from app.backend.crtk.jointmap import load_joint_map
    from app.backend.recording.mcap_read import scan

    jm = load_joint_map("snake5mm")
    sc = scan(directory / "session.mcap")
    assert sc.complete, sc.problem
    by_topic: dict[str, list] = {}
    for m in sc.messages:
        by_topic.setdefault(m.topic, []).append(m.msg)
        stamp = m.msg.header.stamp
        assert stamp.sec * 1_000_000_000 + stamp.nanosec == m.log_time_ns, m.topic  # one clock
    for topic in ("/PSM1/measured_js", "/PSM1/setpoint_js", "/PSM1/servo_jp"):
        assert by_topic[topic], topic
        assert {tuple(js.name) for js in by_topic[topic]} == {jm.names("plain")}, topic
        assert all(len(js.position) == len(jm.joints) for js in by_topic[topic])
    assert {tuple(js.name) for js in by_topic["/ddpmi/measured_js"]} == {jm.input_names}
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["complete"] is True
    written, dropped = len(by_topic["/ddpmi/measured_js"]), manifest["stats"]["steps_dropped"]
    assert written <= manifest["outcome"]["steps"] <= written + dropped  # real time: may drop
    assert manifest["outcome"]["steps_to_converge"] == result["steps"]
