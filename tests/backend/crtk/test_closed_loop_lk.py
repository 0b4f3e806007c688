"""``ddpmi run --arm crtk --tracker lk --points ...`` converges against ``ddpmi dvrk-sim``
rendering the bare-metal instrument: the paper's setup (LK on given feature points) through
the CRTK bridge and a ROS image topic, both as processes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.backend.crtk.test_closed_loop import ROOT, dvrk_sim_process

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope="module")
def metal_sim(tmp_path_factory):
    yield from dvrk_sim_process(tmp_path_factory, "--appearance", "metal")


def test_lk_on_given_points_converges_through_the_bridge(metal_sim) -> None:
    from sim import SimWorld

    with SimWorld("free", robot="endowrist5", seed=0, appearance="metal") as world:
        tip = world.true_points()[-1]  # the operator's pick: the tip in the image at home
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            "--arm",
            "crtk",
            "--robot",
            "endowrist5",
            "--scene",
            "free",
            "--tracker",
            "lk",
            "--points",
            f"{tip[0]:.2f},{tip[1]:.2f}",
            "--target",
            f"{tip[0] - 12:.2f},{tip[1] + 6:.2f}",
            "--max-steps",
            "600",
            "--json",
        ],
        cwd=ROOT,
        env=metal_sim,
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["converged"] and result["fault"] is None, result
