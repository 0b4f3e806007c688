"""The recordings folder as the API and GUI see it: a list, and one entry by name.

A name is a single folder name inside the recordings folder; anything else (``..``,
slashes, absolute paths, symlinks that leave the folder) is refused, never resolved.
"""

from __future__ import annotations

import json
import pathlib
import re
from typing import Any

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,200}$")


class RecordingNameError(ValueError):
    """A recording name that is not a plain folder name inside the recordings folder."""


def resolve_recording(root: str | pathlib.Path, name: str) -> pathlib.Path:
    """The folder of recording ``name`` under ``root``.

    Raises:
        RecordingNameError: for names with path separators, ``..``, or that resolve outside ``root``.
        FileNotFoundError: when no such recording exists.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise RecordingNameError(
            f"not a recording name: {name!r} (a folder name inside the recordings folder)"
        )
    base = pathlib.Path(root).resolve()
    path = (base / name).resolve()
    if path.parent != base:
        raise RecordingNameError(f"recording {name!r} resolves outside the recordings folder")
    if not path.is_dir():
        raise FileNotFoundError(f"no recording named {name!r} in {base}")
    return path


def _manifest(path: pathlib.Path) -> dict[str, Any] | None:
    try:
        return json.loads((path / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


def recording_info(root: str | pathlib.Path, name: str) -> dict[str, Any]:
    """Name, files and manifest of one recording."""
    path = resolve_recording(root, name)
    files = sorted(p.name for p in path.iterdir() if p.is_file())
    return {"name": name, "files": files, "manifest": _manifest(path)}


def list_recordings(root: str | pathlib.Path) -> list[dict[str, Any]]:
    """Every recording folder under ``root`` (newest name first) with its manifest summary."""
    base = pathlib.Path(root)
    if not base.is_dir():
        return []
    out = []
    for p in sorted(base.iterdir(), reverse=True):
        if not p.is_dir() or p.is_symlink() or not _NAME.fullmatch(p.name):
            continue
        m = _manifest(p) or {}
        out.append(
            {
                "name": p.name,
                "robot": m.get("robot"),
                "scene": m.get("scene"),
                "method": m.get("method"),
                "start_time": m.get("start_time"),
                "outcome": m.get("outcome"),
                "complete": m.get("complete"),  # null before format 2 and while recording
                "cut": m.get("cut"),
                "has_mcap": (p / "session.mcap").is_file(),
            }
        )
    return out
