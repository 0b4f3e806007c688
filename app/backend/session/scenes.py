"""The simulator's scenes as sessions see them: the built-in names and a scene file's text.

Both work without the simulator installed (a hardware-only console): no names, and the text of
a scene file given by path.
"""

from __future__ import annotations

import pathlib


def builtin_scenes() -> tuple[str, ...]:
    """The simulator's built-in scene names; empty where the simulator cannot be imported."""
    try:
        from sim.scene_parse import list_scenes

        return tuple(list_scenes())
    except Exception:  # noqa: BLE001 - a hardware-only install has no simulator
        return ()


def scene_text(scene: str) -> str | None:
    """The text of the scene file (built-in name or path), or None when unreadable."""
    try:
        from sim.scene import scene_path

        return pathlib.Path(scene_path(scene)).read_text()
    except Exception:  # noqa: BLE001 - text is informational only
        p = pathlib.Path(scene)
        return p.read_text() if p.is_file() else None
