"""Session recording: MCAP (durable) + ``.rrd`` (Rerun) + ``manifest.json``, and readers.

Public names are imported lazily, so that the logger process and light users do not pay
for pandas or Rerun:

* :class:`Recorder`, :class:`RecorderConfig`, :class:`RecorderHealth` - record sessions;
* :class:`SessionMeta`, :class:`SessionSink`, :func:`install_signal_handlers`;
* :func:`load_recording`, :class:`Recording` - read them back;
* :class:`RecordingError` (and ``RecordingMissingError``, ``RecordingDamagedError``).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Recorder": "recorder",
    "RecorderHealth": "recorder",
    "RecorderConfig": "config",
    "SessionMeta": "meta",
    "software_versions": "meta",
    "SessionSink": "sink",
    "install_signal_handlers": "sink",
    "load_recording": "reader",
    "Recording": "reader",
    "RecordingError": "errors",
    "RecordingMissingError": "errors",
    "RecordingDamagedError": "errors",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
