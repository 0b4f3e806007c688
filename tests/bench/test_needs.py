"""A benchmark that needs more than the console install says what to install."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from app.bench import needs
from tests.support.json_stdout import json_error

ROOT = Path(__file__).resolve().parents[2]


def test_a_missing_package_or_browser_is_named_with_what_to_install(monkeypatch):
    monkeypatch.setitem(needs.MODULES, "gui", ("playwright", "no_such_module_xyz"))
    monkeypatch.setitem(needs.EXECUTABLES, "gui", (("/no/such/chromium", "install a browser"),))
    why = needs.missing("gui")
    assert why is not None
    assert "no_such_module_xyz" in why and ".[bench]" in why
    assert "/no/such/chromium" in why and "install a browser" in why
    assert "playwright" not in why  # installed here: not named


def test_nothing_missing_is_none():
    assert needs.missing("step") is None


def test_bench_exits_2_with_the_message_before_starting():
    """`ddpmi bench gui --json` with a module that is not installed (as playwright after
    `make console`): exit 2, the message on stderr, and one error object on stdout."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}"}
    code = (
        "import sys; from app.bench import needs;"
        "needs.MODULES['gui'] = ('playwright_not_installed_here',);"
        "from app.cli import main; sys.exit(main(['bench', 'gui', '--json']))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=False
    )
    assert p.returncode == 2 and "playwright_not_installed_here" in json_error(p.stdout)
    assert "playwright_not_installed_here" in p.stderr and "pip install" in p.stderr
