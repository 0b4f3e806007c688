"""``ddpmi bench phases``: log one run's detector inputs, replay them, one JSON object out."""

from __future__ import annotations

import json

from app.bench import phases
from app.control.phases import CONTACT


def test_record_then_score_replays_the_engine_labels(tmp_path, capsys):
    data = tmp_path / "logs"
    args = ["--data", str(data), "--seeds", "101", "--robots", "endowrist5", "--scenes", "free"]
    assert phases.main(["record", *args]) == 0
    (run,) = phases.load_runs(data)
    labels = phases.replay(run)
    assert list(labels) == list(run["engine_phase"])  # offline = online
    capsys.readouterr()
    assert phases.main(["score", "--data", str(data), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # free space: no true contact; the score counts the run by the labels it replayed (how
    # often free runs carry a CONTACT label is the battery's figure, not a test threshold)
    free_clean = 0.0 if CONTACT in labels else 1.0
    assert out["all"]["contacts"] == 0 and out["all"]["free_runs_without_contact"] == free_clean


def test_score_without_logs_is_an_error(tmp_path):
    assert phases.main(["score", "--data", str(tmp_path)]) == 2
