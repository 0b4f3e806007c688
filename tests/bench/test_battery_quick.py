"""``ddpmi bench battery --quick``: the report and figures are produced and the oracle converges.

A smoke test of the whole battery (both robots, two scenes, every method, the studies);
it asserts no tuning numbers.
"""

from __future__ import annotations

import json

from app.backend.session.presets import METHODS
from app.bench.battery import main


def test_quick_battery_writes_the_report(tmp_path, capsys):
    assert main(["--quick", "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    report = (tmp_path / "report.md").read_text()
    for section in (
        "## Main table",
        "## Targets for `ddpmi`",
        "## Per experiment",
        "## Ĵ(0) scale",
        "## β with the best Ĵ(0)",
        "## Crashed or failed runs",
    ):
        assert section in report, section
    runs = json.loads((tmp_path / "results.json").read_text())["runs"]
    assert len(runs) == summary["runs"]
    assert {r["method"] for r in runs if r["group"] == "main"} == set(METHODS)
    for exp in ("endowrist5_free", "endowrist5_rigid_flat", "cm3_free", "cm3_free_shape"):
        png = tmp_path / f"main_{exp}.png"
        assert png.read_bytes()[:4] == b"\x89PNG", exp
    assert (tmp_path / "j0_study.png").exists() and (tmp_path / "beta_study.png").exists()
    oracle = [r for r in runs if r["method"] == "oracle" and r["experiment"] == "endowrist5/free"]
    assert oracle and all(r["converged"] and r["error"] is None for r in oracle)
