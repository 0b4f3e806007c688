"""Report statistics and rendering on synthetic rows (no simulator)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from app.bench.report import summarize, write_report
from app.bench.report.stats import best_j0_scale, detection_of, steps_of
from app.bench.report.targets import TARGETS, targets_section


def _row(label, steps, converged=True, exp="endowrist5/rigid_flat", group="main", **kw):
    r = {
        "group": group,
        "experiment": exp,
        "label": label,
        "method": label,
        "seed": 0,
        "converged": converged,
        "steps": steps,
        "final_ede_px": 0.8 if converged else 9.0,
        "max_steps": 1500,
        "error": None,
        "contacts_true": [],
        "contacts_detected": [],
        "goal": "target",
        "eps_px": 1.0,
    }
    r.update(kw)
    return r


def test_failures_count_the_full_budget_and_errors_fail():
    assert steps_of(_row("paper", 300, converged=False)) == 1500
    assert steps_of(_row("paper", 30, error="crashed: x")) == 1500
    rows = [_row("ddpmi", s) for s in (100, 120, 140)] + [_row("ddpmi", 900, converged=False)]
    rows += [_row("oracle", 50), _row("oracle", 70)]
    stats = {s.label: s for s in summarize(rows)}
    d = stats["ddpmi"]
    assert d.runs == 4 and d.success == 0.75
    assert d.median_steps == pytest.approx(130.0)  # median of 100, 120, 140, 1500
    assert d.rel_oracle == pytest.approx(130.0 / 60.0)
    assert stats["oracle"].rel_oracle == pytest.approx(1.0)


def test_detection_merges_chattering_truth_and_counts_false_alarms():
    r = _row(
        "ddpmi", 200, contacts_true=[[50, 60], [62, 70]], contacts_detected=[[52, 80], [150, 160]]
    )
    d = detection_of(r)
    assert d.true_contacts == 1 and d.detected == 1 and d.delays == (2,)
    assert d.false_alarms == 1 and d.contact_free_steps == 200 - 21


def test_best_j0_prefers_success_then_speed():
    rows = [
        _row("J0 x1", 400, group="j0"),
        _row("J0 x100", 150, group="j0"),
        _row("J0 x10000", 90, converged=False, group="j0"),
    ]
    assert best_j0_scale(rows) == 100.0
    assert best_j0_scale([]) == 100.0


def test_targets_say_where_ddpmi_falls_short():
    rows = [_row("ddpmi", 300), _row("oracle", 100), _row("paper", 400)]
    text = "\n".join(targets_section(summarize(rows)))
    assert "**not met**" in text and "endowrist5/rigid_flat 3.00" in text
    assert "What was tried for the targets not met:" in text
    assert f"- {TARGETS['steps']}: docs/method.md" in text
    assert f"- {TARGETS['success']}:" not in text  # met: nothing to explain


def _trace(n, phase="converging"):
    return {
        "step": list(range(n)),
        "ede": list(np.linspace(80, 0.9, n)),
        "ymm": list(np.linspace(1, 50, n)),
        "phase": [phase] * n,
        "contact": [False] * n,
        "points": [[[100 + k, 120 - k / 2]] for k in range(n)],
        "gamma_d": [150.0, 95.0],
        "status": ["ok"] * n,
    }


def test_write_report_makes_tables_figures_and_json(tmp_path):
    frame = np.full((240, 320, 3), 90, np.uint8)
    rows = [
        _row("ddpmi", 60, trace=_trace(60), frame=frame),
        _row("oracle", 40, trace=_trace(40), frame=frame),
        _row("pmd", 1500, converged=False, error="crashed: worker process died twice"),
        _row("J0 x1", 200, group="j0", exp="J0 scale", trace=_trace(200)),
        _row("J0 x100", 80, group="j0", exp="J0 scale", trace=_trace(80)),
    ]
    path = write_report(rows, tmp_path, {"wall_s": 12.0}, {"j0": ["J0 x1", "J0 x100"]})
    text = path.read_text()
    assert "## Main table" in text and "| endowrist5/rigid_flat |" in text
    assert "crashed: worker process died twice" in text
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "main_endowrist5_rigid_flat.png" in pngs and "j0_study.png" in pngs
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 120_000
    data = json.loads((tmp_path / "results.json").read_text())
    assert len(data["runs"]) == 5 and "frame" not in data["runs"][0]
    assert not math.isnan(summarize(rows)[0].median_steps)


def test_row_store_resumes_and_restores_frames(tmp_path):
    from app.bench.battery_specs import RunSpec
    from app.bench.battery_store import RowStore, spec_key

    store = RowStore(tmp_path, resume=False)
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[10:20, 30:40] = (255, 0, 0)
    store.append(_row("ddpmi", 60, trace=_trace(60), frame=frame, render=False))
    with (tmp_path / "rows.jsonl").open("a") as f:
        f.write('{"cut short')  # a kill in the middle of a line
    again = RowStore(tmp_path, resume=True)
    spec = RunSpec("main", "endowrist5/rigid_flat", "endowrist5", "rigid_flat", "ddpmi", 0)
    assert spec_key(spec) in again.done and len(again.rows) == 1
    np.testing.assert_array_equal(again.load()[0]["frame"], frame)
    assert RowStore(tmp_path, resume=False).rows == []
