"""``ddpmi run --method yip2014|oracle|pmd`` on the simulated 5 mm instrument in free space."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.backend.session.headless import RunConfig, RunError, run_session
from tests.support.json_stdout import json_error


@pytest.mark.parametrize("method", ["yip2014", "oracle", "pmd"])
def test_baseline_converges_in_free_space(method):
    result, records = run_session(
        RunConfig(
            robot="endowrist5",
            scene="free",
            target="random",
            method=method,
            render=False,
            max_steps=600,
        ),
        keep_records=True,
    )
    assert result["method"] == method and result["fault"] is None
    assert result["converged"], result
    assert result["final_ede_px"] <= result["eps_px"]
    # the robot never left its limits
    lo, hi = [-1.3, -1.3, -1.2], [1.3, 1.3, 1.2]
    assert all(lo[i] <= r.theta_cmd[i] <= hi[i] for r in records for i in range(3))


def test_sim_only_baselines_refuse_the_dvrk():
    with pytest.raises(RunError, match="needs the simulator"):
        run_session(RunConfig(method="oracle", arm="crtk", target="100,100"))


def test_cli_rejects_an_unknown_method():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            "--method",
            "magic",
            "--target",
            "random",
            "--no-render",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and "invalid choice" in proc.stderr and "ddpmi" in proc.stderr
    assert "invalid choice" in json_error(proc.stdout)  # one error object, nothing half-printed
