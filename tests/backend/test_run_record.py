"""``ddpmi run --record DIR`` writes a recording that replays in all three modes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.support.json_stdout import json_error


def ddpmi(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "session"
    p = ddpmi(
        "run",
        "--method",
        "paper",
        "--robot",
        "endowrist5",
        "--scene",
        "free",
        "--target",
        "random",
        "--max-steps",
        "80",
        "--record",
        str(out),
        "--json",
    )
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    assert result["recording"] == str(out)
    return out, result


def test_files_and_manifest(recording):
    out, result = recording
    assert {"session.mcap", "session.rrd", "manifest.json"} <= {f.name for f in out.iterdir()}
    m = json.loads((out / "manifest.json").read_text())
    assert (m["robot"], m["scene"], m["seed"], m["method"]) == ("endowrist5", "free", 0, "paper")
    assert m["outcome"]["status"] in ("converged", "not_converged")
    # one meaning of outcome.steps: the session's step count; the run's own figure apart
    from app.backend.recording import load_recording

    assert m["outcome"]["steps"] == len(load_recording(out).steps)
    want = result["steps"] if result["converged"] else None
    assert m["outcome"]["steps_to_converge"] == want
    assert m["complete"] is True and m["cut"] is None


@pytest.mark.parametrize("mode", ["recompute", "rerun-sim", "view"])
def test_replays_in_every_mode(recording, mode, tmp_path):
    out, _ = recording
    extra = ["--save", str(tmp_path / "view.rrd")] if mode == "view" else []
    p = ddpmi("replay", str(out), "--mode", mode, *extra)
    assert p.returncode == 0, p.stdout + p.stderr
    if mode == "recompute":
        assert "bit for bit" in p.stdout
    if mode == "view":
        assert (tmp_path / "view.rrd").stat().st_size > 0


def test_record_into_an_unwritable_place_is_a_clear_error(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")  # nobody, not even root, can make a folder inside it
    p = ddpmi(
        "run",
        "--target",
        "random",
        "--no-render",
        "--max-steps",
        "5",
        "--record",
        str(blocker / "x"),
        "--json",
    )
    assert p.returncode == 2, p.stderr
    assert "--record" in p.stderr and "--record" in json_error(p.stdout)
