"""The ``rerun`` CLI binary that rerun-sdk installs (``rerun_cli/rerun``), run directly.

``python -m rerun_cli`` (and the ``rerun`` console script) run that binary but exit 0 whatever
it returned, so a caller that checks the exit status must call the binary itself.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path


class RerunCliMissing(RuntimeError):
    """No rerun binary was found (rerun-sdk not installed, or installed without it)."""


def rerun_binary() -> str:
    """Path of the bundled ``rerun`` executable (``$RERUN_CLI_PATH`` overrides it).

    Raises:
        RerunCliMissing: when neither exists.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    exe = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    spec = importlib.util.find_spec("rerun_cli")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        candidate = Path(folder) / exe
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    raise RerunCliMissing("the rerun binary of rerun-sdk (rerun_cli/rerun) was not found")


def rerun_env() -> dict[str, str]:
    """The environment for the binary: analytics off (no first-run notice, no network)."""
    return {**os.environ, "RERUN_ANALYTICS": "0"}
