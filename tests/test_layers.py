"""The layers run one way: every import in the tree (at module level or inside a function)
obeys the rules below, so no cycle can come back through a lazy import.

    app.interfaces       the arm, camera, tracker and feature-source protocols: nothing of the project
    app.control          the controller (pure numerics): nothing else of the project
    sim                  the simulator: app.interfaces only
    app.backend          engine, sessions, API, CLI: never app.ui or app.bench
    app.backend.engine   the engine: never sim, the dVRK bridge, the API, the CLI or recording
    app.backend.goals    goal definitions: app.control and app.interfaces only
    app.ui               the console: never sim, nor the engine's internals (its public API:
                         SessionEngine, commands, snapshot, telemetry, config)
"""

from __future__ import annotations

import ast
import pathlib
from typing import NamedTuple

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT = ("app", "sim")


class Rule(NamedTuple):
    """Modules under ``layer`` may import the project only from ``allowed`` (None: anything)
    and never from ``forbidden``."""

    layer: str
    allowed: tuple[str, ...] | None
    forbidden: tuple[str, ...] = ()


ENGINE_INTERNALS = tuple(
    f"app.backend.engine.{m}"
    for m in (
        "core",
        "context",
        "state",
        "handlers",
        "loop",
        "watchdogs",
        "goal_commands",
        "path_following",
        "arbiter",
        "parts",
        "events",
        "samples",
        "realtime",
    )
)

RULES = (
    Rule("app.interfaces", allowed=("app.interfaces",)),
    Rule("app.control", allowed=("app.control",)),
    Rule("sim", allowed=("sim", "app.interfaces")),
    Rule("app.backend", allowed=None, forbidden=("app.ui", "app.bench")),
    Rule(
        "app.backend.engine",
        allowed=None,
        forbidden=(
            "sim",
            "app.backend.crtk",
            "app.backend.api",
            "app.backend.cli",
            "app.backend.recording",
            "app.backend.rerun_log",
        ),
    ),
    Rule("app.backend.goals", allowed=("app.backend.goals", "app.control", "app.interfaces")),
    Rule("app.ui", allowed=None, forbidden=("sim", "app.bench", *ENGINE_INTERNALS)),
)


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def module_name(path: pathlib.Path, root: pathlib.Path = ROOT) -> str:
    """``app/backend/engine/core.py`` -> ``app.backend.engine.core``; a package's ``__init__`` is the package."""
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, imported module)`` for every import statement anywhere in ``source``
    (relative imports resolved against ``module``)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            # `from app.backend import session_factory` imports a module too
            out += [(node.lineno, name)] + [(node.lineno, f"{name}.{a.name}") for a in node.names]
    return out


def violations(module: str, imports: list[tuple[int, str]]) -> list[str]:
    """What ``module`` imports against :data:`RULES`."""
    bad = []
    for rule in RULES:
        if not _within(module, rule.layer):
            continue
        for line, name in imports:
            if not any(_within(name, p) for p in PROJECT):
                continue
            if rule.allowed is not None and not any(_within(name, a) for a in rule.allowed):
                bad.append(
                    f"{module}:{line} imports {name} ({rule.layer} may import only {rule.allowed})"
                )
            if any(_within(name, f) for f in rule.forbidden):
                bad.append(
                    f"{module}:{line} imports {name} ({rule.layer} must not import {rule.forbidden})"
                )
    return sorted(set(bad))


def _tree() -> list[pathlib.Path]:
    return sorted(p for top in PROJECT for p in (ROOT / top).rglob("*.py"))


def test_the_tree_is_layered() -> None:
    bad = []
    for path in _tree():
        module = module_name(path)
        bad += violations(module, imports_of(path.read_text(), module, path.name == "__init__.py"))
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_every_layer_exists() -> None:
    modules = {module_name(p) for p in _tree()}
    for rule in RULES:
        assert rule.layer in modules, f"{rule.layer} is gone: update RULES"


@pytest.mark.parametrize(
    ("module", "source", "is_package", "offends"),
    [
        ("sim.arm", "def f():\n    from app.backend.engine import x\n", False, True),
        ("sim.arm", "from app.interfaces.arm import Arm\n", False, False),
        ("app.control.step", "from ..backend import api\n", False, True),
        ("app.control", "from . import step\n", True, False),
        ("app.ui.console", "import sim.scene\n", False, True),
        ("app.ui.console", "from app.backend import session_factory\n", False, False),
        (
            "app.backend.api.server",
            "if TYPE_CHECKING:\n    from app.ui import console\n",
            False,
            True,
        ),
        ("app.interfaces.arm", "import numpy as np\n", False, False),
        ("app.ui.panels.run", "from app.backend.engine.loop import ControlStep\n", False, True),
        ("app.ui.panels.run", "from app.backend.engine import commands as c\n", False, False),
        ("app.backend.engine.core", "import sim\n", False, True),
    ],
)
def test_the_rules_catch_what_they_should(
    module: str, source: str, is_package: bool, offends: bool
) -> None:
    assert bool(violations(module, imports_of(source, module, is_package))) is offends
