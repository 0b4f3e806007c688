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
