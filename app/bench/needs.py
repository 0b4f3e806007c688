"""What a benchmark needs beyond the console's install, checked before it starts.

`make console` installs the package without extras; `ddpmi bench gui` drives a real browser
and the battery and `bench beyond` draw figures, so they say what to install instead of
failing with an ImportError halfway.
"""

from __future__ import annotations

import importlib.util
import os

#: benchmark -> Python modules it imports (all in the `bench` extra)
MODULES: dict[str, tuple[str, ...]] = {
    "gui": ("playwright",),
    "rerun": ("playwright",),
    "battery": ("matplotlib",),
    "beyond": ("matplotlib",),
}
#: benchmark -> executables it starts, with the Debian set-up that provides them
EXECUTABLES: dict[str, tuple[tuple[str, str], ...]] = {
    "gui": (("/usr/bin/chromium", "scripts/setup-system.sh browser (or: make system)"),),
    "rerun": (("/usr/bin/chromium", "scripts/setup-system.sh browser (or: make system)"),),
}
INSTALL = "pip install -e '.[bench]' (in the console's venv: .venv/bin/pip install -e '.[bench]')"


def missing(bench: str) -> str | None:
    """Why ``ddpmi bench <bench>`` cannot run here, with what to install; None if it can."""
    mods = [m for m in MODULES.get(bench, ()) if importlib.util.find_spec(m) is None]
    exes = [(p, how) for p, how in EXECUTABLES.get(bench, ()) if not os.path.exists(p)]
    if not mods and not exes:
        return None
    lines = [f"ddpmi bench {bench} needs what the console install leaves out:"]
    if mods:
        lines.append(f"  Python package(s) {', '.join(mods)}: {INSTALL}")
    lines += [f"  {path}: {how}" for path, how in exes]
    return "\n".join(lines)
