"""``manifest.json``: what a recording is, readable without any MCAP or Rerun tool.

Written when the session opens (``end_time`` null, ``outcome`` null) and rewritten
atomically (temporary file + rename) when it closes, so a crash leaves the first version.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from app.backend.recording.errors import (
    RecordingDamagedError,
    RecordingError,
    RecordingMissingError,
)
from app.backend.recording.meta import SessionMeta, iso_utc

MANIFEST = "manifest.json"
MCAP_FILE = "session.mcap"
RRD_FILE = "session.rrd"
#: Bumped when the layout of a recording changes incompatibly.
FORMAT_VERSION = 1


def build_manifest(meta: SessionMeta, *, rrd: bool) -> dict[str, Any]:
    """The manifest of a session that has just opened."""
    return {
        "format_version": FORMAT_VERSION,
        "robot": meta.robot,
        "scene": meta.scene,
        "seed": meta.seed,
        "method": meta.method,
        "arm_namespace": meta.arm_namespace,
        "joint_names": list(meta.joint_names),
        "marker_names": list(meta.marker_names),
        "parameters": meta.config,
        "start_time": iso_utc(meta.start_time_s),
        "start_time_s": meta.start_time_s,
        "end_time": None,
        "end_time_s": None,
        "outcome": None,
        "software": meta.versions,
        "files": {"mcap": MCAP_FILE, "rrd": RRD_FILE if rrd else None},
        "stats": {},
    }


def finish_manifest(
    manifest: dict[str, Any], *, end_time_s: float, outcome: dict[str, Any], stats: dict[str, Any]
) -> dict[str, Any]:
    """A copy of ``manifest`` completed with end time, outcome and writer statistics."""
    done = dict(manifest)
    done.update(end_time=iso_utc(end_time_s), end_time_s=end_time_s, outcome=outcome, stats=stats)
    return done


def write_manifest(directory: Path, manifest: dict[str, Any]) -> Path:
    """Write ``directory/manifest.json`` atomically.

    Raises:
        RecordingError: the folder is not writable or the disk is full.
    """
    path = Path(directory) / MANIFEST
    tmp = path.with_suffix(".json.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(manifest, f, indent=2, allow_nan=True, default=str)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise RecordingError(f"cannot write {path}: {exc.strerror or exc}") from exc
    return path


def read_manifest(directory: Path) -> dict[str, Any]:
    """Load ``directory/manifest.json``.

    Raises:
        RecordingMissingError: the file is missing.
        RecordingDamagedError: it is not valid JSON or not an object.
    """
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise RecordingMissingError(f"{path} is missing")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordingDamagedError(f"{path} is damaged: {exc}") from exc
    if not isinstance(data, dict):
        raise RecordingDamagedError(f"{path} is damaged: expected a JSON object")
    return data
