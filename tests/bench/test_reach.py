"""``ddpmi bench reach`` on a scene whose sampler finds no target: each such target is
counted as not converged ("no target") and the benchmark still prints its one object."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

from tests.support.json_stdout import json_error

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: an obstacle 0.3 m away: no move touches it, so no target with contact can be sampled
NOWHERE = """\
description = "an obstacle out of reach"
robot = "endowrist5"

[camera]
lookat = [0.009, 0.0, -0.003]
distance_m = 0.042

[[obstacles]]
name = "far_block"
shape = "box"
size = [0.002, 0.002, 0.002]
pos = [0.0, 0.3, 0.3]
stiffness = { kind = "rigid" }

[target]
contact = "required"
tries = 2
"""


def test_a_target_the_sampler_cannot_find_is_counted_and_the_bench_goes_on(tmp_path):
    scene = tmp_path / "nowhere.toml"
    scene.write_text(NOWHERE)
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "bench", "reach", "--json", "--robots", "endowrist5"]
        + ["--scenes", str(scene), "--targets", "2", "--timeout-s", "3"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={**os.environ, "PYTHONPATH": path},
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (case,) = json.loads(proc.stdout)["cases"]
    assert case["end_states"] == ["no target", "no target"]
    assert case["converged"] == 0 and case["time_to_target_s"] == [None, None]
    assert "no target with contact='required' in 2 tries" in proc.stderr


def test_a_malformed_scene_is_named_in_one_line_and_exits_2(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text('description = "no camera"\nrobot = "endowrist5"\n')
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "bench", "reach", "--json", "--scenes", str(scene)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=tmp_path,
    )
    assert proc.returncode == 2 and "expected a table" in json_error(proc.stdout)
    assert proc.stderr.strip().endswith("key 'camera': expected a table")
    assert "Traceback" not in proc.stderr
