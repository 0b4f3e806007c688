"""Every ``ddpmi ... --json`` command prints exactly one JSON object on stdout, nothing else
(banners, progress bars and notes go to stderr). Each runs for real, as a process, with its
smallest options; the figures they print are not checked here, only the contract."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: (id, arguments after ``ddpmi``, marks); ``{tmp}`` is the test's temporary folder
COMMANDS = [
    ("run", "run --json --target random --max-steps 20", ()),
    ("run-record", "run --json --target random --max-steps 20 --record {tmp}/rec", ()),
    ("bench-step", "bench step --json --steps 20 --warmup 2", ()),
    ("bench-sim", "bench sim --json --quick", (pytest.mark.slow,)),
    ("bench-record", "bench record --json --seconds 1 --frames synthetic", ()),
    ("bench-soak", "bench soak --json --sim-s 10 --sample-s 2 --no-render --no-record", ()),
    (
        "bench-soak-load",
        "bench soak --json --load 1 --load-s 40 --inject-every-s 5 --no-browser",
        (pytest.mark.slow,),
    ),
    ("bench-perf", "bench perf --json --only step", ()),
    ("bench-track", "bench track --json --frames 20 --robots cm3 --conditions clean blur", ()),
    (
        "bench-phases",
        "bench phases record --json --seeds 100 --robots endowrist5 --scenes free"
        " --max-steps 20 --data {tmp}/phases",
        (),
    ),
    (
        "bench-beyond",
        "bench beyond --json --seeds 1 --max-steps 20 --experiments s_shape --out {tmp}/beyond",
        (),
    ),
    (
        "bench-battery",
        "bench battery --json --quick --seeds 1 --methods paper --robots endowrist5"
        " --scenes free --max-steps 30 --workers 1 --rendered-seeds 0 --no-candidates"
        " --oracle-seeds 0 --study-seeds 0 --out {tmp}/battery",
        (pytest.mark.slow,),
    ),
    (
        "bench-reach",
        "bench reach --json --robots endowrist5 --scenes free --targets 1 --timeout-s 3",
        (),
    ),
    ("bench-crtk", "bench crtk --json --n 10", (pytest.mark.ros,)),
    ("bench-gui", "bench gui --json --clicks 2", (pytest.mark.browser, pytest.mark.slow)),
    (
        "bench-rerun",
        "bench rerun --json --checkpoints-s 6 --open-after-s 1 --window-s 3",
        (pytest.mark.browser, pytest.mark.slow),
    ),
]


def _requirements(name: str) -> str | None:
    """Why ``name`` cannot run on this machine (None: it can)."""
    if name in ("bench-gui", "bench-rerun") and not pathlib.Path("/usr/bin/chromium").exists():
        return "Debian chromium is not installed"
    if name == "bench-crtk":
        from app.backend.crtk._rospy import RosUnavailable, import_rospy

        try:
            import_rospy()
        except (RosUnavailable, ImportError) as exc:
            return f"ROS 1 not installed ({exc})"
    return None


def only_one_object(stdout: str) -> dict:
    """The single JSON object ``stdout`` holds (raises when it holds anything else)."""
    obj, end = json.JSONDecoder().raw_decode(stdout.lstrip())
    rest = stdout.lstrip()[end:]
    assert not rest.strip(), f"more than one JSON object on stdout: {rest[:200]!r}"
    assert isinstance(obj, dict), f"stdout holds a {type(obj).__name__}, not an object"
    return obj


@pytest.mark.parametrize(
    ("name", "args"), [pytest.param(i, a, id=i, marks=m) for i, a, m in COMMANDS]
)
def test_a_json_command_prints_exactly_one_object_on_stdout(name, args, tmp_path):
    missing = _requirements(name)
    if missing:
        pytest.skip(missing)
    argv = args.replace("{tmp}", str(tmp_path)).split()
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", *argv],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    obj = json.loads(proc.stdout)  # exactly one JSON document: nothing before or after it
    assert only_one_object(proc.stdout) == obj and obj
    if name == "bench-rerun":  # the viewer was read, the engine stepped, the figures are keyed
        assert set(obj["viewer_lag_s"]) == {"6"} and obj["samples"], obj
        assert obj["engine_steps"] > 0 and obj["recording_entities"] > 0, obj
    if name == "bench-soak-load":  # every fault injected on purpose was caught (and held)
        assert obj["faults_injected"] >= 1 and obj["faults_caught"] == obj["faults_injected"], obj


def test_the_checker_refuses_a_banner_or_two_objects():
    with pytest.raises(ValueError):
        only_one_object("viser banner\n{}")
    with pytest.raises(AssertionError):
        only_one_object('{"a": 1}\n{"b": 2}\n')
    assert only_one_object('{"a": 1}\n') == {"a": 1}


def test_every_json_command_is_covered():
    """A new ``--json`` benchmark must be added to :data:`COMMANDS`."""
    from app.bench import BENCHES

    covered = {a.split()[1] for _, a, _ in COMMANDS if a.startswith("bench ")}
    assert covered == set(BENCHES), set(BENCHES) - covered
