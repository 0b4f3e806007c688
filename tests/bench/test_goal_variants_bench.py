"""``ddpmi bench beyond``: a short real run writes the report section, its figure and rows."""

from __future__ import annotations

import json

from app.bench.goal_variants import main


def test_short_run_writes_report_figures_and_results(tmp_path, capsys):
    out = tmp_path / "beyond"
    argv = ["--out", str(out), "--seeds", "1", "--max-steps", "120", "--experiments", "s_shape"]
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"report": str(out / "report.md"), "runs": 2, "errors": 0}
    rows = json.loads((out / "results.json").read_text())
    assert [r["method"] for r in rows] == ["paper", "ddpmi"]
    assert all(r["unit"] == "1/kpx" and r["ede_trace"] for r in rows)
    report = (out / "report.md").read_text()
    assert "### S-shape goals" in report and "| cm3 | ddpmi | sampled |" in report
    assert "![s_shape_ede.png](s_shape_ede.png)" in report
    assert (out / "s_shape_ede.png").read_bytes()[:4] == b"\x89PNG"


def test_unknown_experiment_exits_2(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--experiments", "nope"]) == 2
    assert "experiments must be among" in capsys.readouterr().err
