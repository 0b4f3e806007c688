"""Choose MuJoCo's OpenGL backend before :mod:`mujoco` is imported.

``MUJOCO_GL`` is read once, when ``mujoco`` is first imported, so :mod:`sim` sets it at the
very top of its ``__init__``. A value the user set is kept. Otherwise: ``egl`` when Mesa's
libEGL is installed (headless, CPU llvmpipe), else ``osmesa`` when libOSMesa is
(``scripts/setup-system.sh rendering`` installs both). ``glfw`` needs a display and is never
chosen. If EGL is present but broken, set ``MUJOCO_GL=osmesa`` by hand.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import warnings


def configure_gl() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) if unset; returns the backend in use."""
    chosen = os.environ.get("MUJOCO_GL", "")
    if chosen:
        return chosen
    if "mujoco" in sys.modules:
        warnings.warn(
            "mujoco was imported before sim: MUJOCO_GL is unset, offscreen rendering may fail; "
            "import sim first or set MUJOCO_GL=egl",
            stacklevel=2,
        )
        return ""
    if ctypes.util.find_library("EGL"):
        chosen = "egl"
    elif ctypes.util.find_library("OSMesa"):
        chosen = "osmesa"
    else:
        return ""
    os.environ["MUJOCO_GL"] = chosen
    os.environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen


GL_BACKEND = configure_gl()
"""The backend chosen at import (``""`` when none was found or mujoco came first)."""
