"""The ``ddpmi`` entry point: version, plain help text, the default method, console options,
one strict JSON object on stdout for every ``--json`` command, failing or not."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest

from app.backend.cli import json_out
from app.backend.cli.args import plain
from app.cli import COMMANDS
from tests.support.json_stdout import json_error

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "COLUMNS": "200", "PYTHONPATH": str(ROOT)}
HELP = [[name] for name in COMMANDS if name not in ("bench", "replay")] + [
    ["replay", "view"],
    ["bench", "step"],
    ["bench", "beyond"],
    ["bench", "soak"],
]


def ddpmi(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_version_is_the_installed_package_metadata():
    p = ddpmi("--version")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"ddpmi {version('ddpmi-console')}"


@pytest.mark.parametrize("command", HELP, ids=" ".join)
def test_help_has_no_markup_artefacts(command):
    p = ddpmi(*command, "--help")
    assert p.returncode == 0, p.stderr
    assert "--" in p.stdout
    for artefact in ("``", ":class:", ":func:", ":data:", ":mod:"):
        assert artefact not in p.stdout, artefact


def test_plain_renders_literals_and_roles_as_single_backticks():
    assert plain("``a`` and :class:`~x.Y` or :func:`f`") == "`a` and `x.Y` or `f`"
    assert plain(None) is None


def test_run_help_lists_the_methods_and_defaults_to_ddpmi():
    out = ddpmi("run", "--help").stdout
    line = next(ln for ln in out.splitlines() if "--method" in ln)
    assert "{ddpmi,paper,yip2014,oracle,pmd}" in line
    assert "(default: ddpmi)" in out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_console_takes_the_crtk_options_of_run():
    """The console reaches the arm the options name: here a rosbridge URL nobody serves,
    which must be the one in the error (not the ROS 1 default), with exit code 2."""
    for command in ("run", "console"):
        out = ddpmi(command, "--help").stdout
        for option in (
            "--crtk.arm.transport",
            "--crtk.arm.rosbridge-url",
            "--crtk.arm.ros-master-uri",
            "--crtk.arm.arm",
            "--crtk.joint-map",
        ):
            assert option in out, (command, option)
    url = f"ws://127.0.0.1:{_free_port()}"
    p = ddpmi(
        "console",
        "--arm",
        "crtk",
        "--crtk.arm.transport",
        "rosbridge",
        "--crtk.arm.rosbridge-url",
        url,
        "--crtk.arm.connect-timeout-s",
        "1",
        "--no-record",
        "--port",
        "0",
        "--api-port",
        "0",
    )
    assert p.returncode == 2, p.stderr
    assert url in p.stderr and "rosbridge" in p.stderr
    assert "GUI" not in p.stdout  # nothing was served


def test_console_refuses_a_step_scale_out_of_range():
    p = ddpmi("console", "--step-scale", "9", "--no-record", "--port", "0", "--api-port", "0")
    assert p.returncode == 2 and "--step-scale must be in (0, 5]" in p.stderr
    assert "GUI" not in p.stdout


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["run", "--scene", "nosuch", "--json"], "unknown scene 'nosuch'"),
        (["run", "--no-such-option", "--json"], "--no-such-option"),
        (
            ["run", "--camera", "opencv:/nonexistent/clip.mp4", "--points", "1,1", "--json"],
            "/nonexistent/clip.mp4",
        ),
        (["bench", "track", "--frames", "0", "--json"], "--frames >= 1"),
    ],
)
def test_a_failing_json_command_still_prints_one_json_object(args, said):
    p = ddpmi(*args)
    assert p.returncode == 2, p.stderr
    assert said in json_error(p.stdout)
    assert said in p.stderr  # the message a reader sees is unchanged


def test_json_output_is_strict_json():
    out = json_out.dumps({"a": math.nan, "b": [1.0, math.inf, (2, -math.inf)], "c": np.float64(3)})
    assert json.loads(out, parse_constant=pytest.fail) == {
        "a": None,
        "b": [1.0, None, [2, None]],
        "c": 3.0,
    }
    assert json_out.dumps({"x": np.array([1.0, np.nan])}) == '{"x": [1.0, null]}'
    with pytest.raises(TypeError):
        json_out.dumps({"x": object()})


def test_an_unexpected_exception_under_json_is_one_error_object_and_exit_1(capsys):
    def broken(argv: list[str]) -> int:
        print("progress ...", file=sys.stderr)
        raise RuntimeError("boom")

    assert json_out.run_json(broken, ["--json"]) == 1
    out, err = capsys.readouterr()
    assert json_error(out, exit_code=1) == "RuntimeError: boom"
    assert "Traceback" in err and "boom" in err


def test_a_json_command_that_prints_its_result_is_left_alone(capsys):
    def fine(argv: list[str]) -> int:
        print('{"ok": true}')
        return 0

    def failed_with_result(argv: list[str]) -> int:
        print('{"ok": false}')
        return 3

    assert json_out.run_json(fine, ["--json"]) == 0
    assert capsys.readouterr().out == '{"ok": true}\n'
    assert json_out.run_json(failed_with_result, ["--json"]) == 3
    assert capsys.readouterr().out == '{"ok": false}\n'
