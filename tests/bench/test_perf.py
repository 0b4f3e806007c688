"""``ddpmi bench perf``: gathers the other benchmarks; a missing or failing one is reported."""

from __future__ import annotations

import json

from app.bench import perf


def test_missing_and_failing_benches_are_reported(monkeypatch):
    monkeypatch.setitem(perf.BENCHES, "nosuch", ())
    assert perf.run_bench("nosuch", 10)["status"] == "missing"
    out = perf.summarize({"sim": {"status": "failed", "detail": "exit 1"}})
    assert out["physics_rtf"]["value"] is None and out["physics_rtf"]["status"] == "failed"
    assert out["log_ms_per_step"]["status"] == "not run"


def test_perf_runs_the_step_bench_and_picks_the_headline(capsys):
    assert perf.main(["--only", "step", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["benches"]["step"]["status"] == "ok"
    assert out["summary"]["controller_step_us"]["value"] > 0
    assert "cores" in out["machine"]


def test_unknown_bench_is_an_argument_error():
    assert perf.main(["--only", "warp"]) == 2


def test_markdown_table_names_every_figure_and_missing_benches():
    from app.bench.perf_table import markdown_table

    out = {
        "machine": "test box",
        "benches": {
            "step": {
                "status": "ok",
                "result": {
                    "default_backend": "daqp",
                    "cases": [
                        {"N": 2, "n": 3, "backend": "daqp", "median_us": 12.5, "p99_us": 40.0}
                    ],
                },
            },
            "gui": {"status": "failed", "detail": "exit 1: no browser"},
        },
    }
    table = markdown_table(out)
    assert "test box" in table and "12.5 / 40 µs" in table
    assert "failed: exit 1: no browser" in table and "not run" in table
