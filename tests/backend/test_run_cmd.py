"""``ddpmi run --json``: the exact interface other tools rely on."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from sim import list_scenes
from tests.support.json_stdout import json_error

KEYS = {
    "converged": bool,
    "steps": int,
    "final_ede_px": (float, type(None)),
    "eps_px": float,
    "robot": str,
    "scene": str,
    "method": str,
    "seed": int,
    "phases": list,
    "contacts_true": list,
    "contacts_detected": list,
    "wall_s": float,
    "recording": (str, type(None)),
}
BUILTIN = (
    "free",
    "rigid_flat",
    "rigid_convex",
    "deformable_flat",
    "deformable_convex",
    "air_cushion",
    "heart_phantom",
    "deformable_object",
)


def ddpmi(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", "run", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def _check(out: dict, robot: str, scene: str, method: str, seed: int) -> None:
    assert set(KEYS) <= set(out)
    for key, typ in KEYS.items():
        assert isinstance(out[key], typ), (key, out[key])
    assert (out["robot"], out["scene"], out["method"], out["seed"]) == (robot, scene, method, seed)
    for p in out["phases"]:
        assert set(p) == {"phase", "start", "end"} and p["start"] <= p["end"]
        assert p["phase"] in ("learning", "converging", "contact", "converged")
    for iv in out["contacts_true"] + out["contacts_detected"]:
        assert len(iv) == 2 and iv[0] <= iv[1]


def test_builtin_scenes_are_the_issue_list():
    assert set(BUILTIN) <= set(list_scenes())


@pytest.mark.parametrize("scene", BUILTIN)
@pytest.mark.parametrize("method", ["paper", "ddpmi"])
def test_every_scene_and_method(scene, method):
    robot = "cm3" if scene in ("deformable_object", "air_cushion") else "endowrist5"
    p = ddpmi(
        "--robot",
        robot,
        "--scene",
        scene,
        "--target",
        "random",
        "--method",
        method,
        "--seed",
        "2",
        "--max-steps",
        "25",
        "--no-render",
        "--json",
    )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    _check(out, robot, scene, method, 2)
    assert out["steps"] <= 25


def test_rendered_run_with_fixed_target():
    p = ddpmi(
        "--robot", "cm3", "--scene", "free", "--target", "160,120", "--max-steps", "10", "--json"
    )
    assert p.returncode == 0, p.stderr
    _check(json.loads(p.stdout), "cm3", "free", "ddpmi", 0)


def test_target_and_radius_together_is_a_mixed_goal():
    p = ddpmi(
        "--robot",
        "cm3",
        "--target",
        "160,120",
        "--radius",
        "300",
        "--max-steps",
        "5",
        "--no-render",
        "--json",
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["goal_kind"] == "mixed"


def test_radius_goal():
    p = ddpmi("--robot", "cm3", "--radius", "300", "--max-steps", "10", "--no-render", "--json")
    assert p.returncode == 0, p.stderr
    _check(json.loads(p.stdout), "cm3", "free", "ddpmi", 0)


@pytest.mark.parametrize(
    "args,message",
    [
        (["--target", "1,2,3"], "U,V"),
        (["--target", "abc"], "U,V"),
        (["--target", "500,10"], "outside"),
        (["--target", "random", "--radius", "300"], "mixed"),
        ([], "exactly one"),
        (["--target", "random", "--method", "magic"], "invalid choice"),
        (["--target", "random", "--robot", "nope"], "robot"),
        (["--target", "random", "--scene", "no_such_scene"], "no_such_scene"),
        (["--target", "random", "--max-steps", "many"], "max-steps"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(args, message):
    p = ddpmi(*args, "--no-render", "--json")
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert message in p.stderr and message in json_error(p.stdout)


def test_malformed_scene_file_names_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nlookat = [0, 0]\n")
    p = ddpmi("--scene", str(bad), "--target", "random", "--no-render", "--json")
    assert p.returncode == 2
    assert "bad.toml" in p.stderr and "lookat" in p.stderr
