"""``manifest.json``: what a recording is, readable without any MCAP or Rerun tool.

Written when the session opens (``complete`` false, ``end_time`` and ``outcome`` null, the
writing process in ``writer``) and rewritten atomically (temporary file + ``os.replace``)
when it closes, with each file's size and sha256 and ``complete`` true when the MCAP got
its footer. A session that ended without its owner's close has ``cut`` set: by the logger
(its parent died, SIGTERM) or, when every process was killed, by the first reader that
finds the opening manifest of a writer that is gone (:func:`mark_cut`).
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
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
#: Bumped when the layout of a recording changes incompatibly (2: the controller's inputs
#: on ``/ddpmi/*_js``, the arm's own joints on ``/<arm>/*``, one clock, file hashes).
FORMAT_VERSION = 2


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
        "complete": False,
        "cut": None,
        "outcome": None,
        "writer": {"pid": os.getpid(), "host": socket.gethostname()},
        "software": meta.versions,
        "files": {
            "mcap": {"name": MCAP_FILE, "bytes": None, "sha256": None},
            "rrd": {"name": RRD_FILE, "bytes": None, "sha256": None} if rrd else None,
        },
        "stats": {},
    }


def file_info(directory: Path, name: str) -> dict[str, Any]:
    """``{"name", "bytes", "sha256"}`` of ``directory/name`` (null size and hash if absent)."""
    path = Path(directory) / name
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while block := f.read(1 << 20):
                digest.update(block)
        return {"name": name, "bytes": path.stat().st_size, "sha256": digest.hexdigest()}
    except OSError:
        return {"name": name, "bytes": None, "sha256": None}


def file_name(entry: Any) -> str | None:
    """The file name of a ``files`` entry (format 2: an object; format 1: the name)."""
    if isinstance(entry, dict):
        name = entry.get("name")
        return name if isinstance(name, str) else None
    return entry if isinstance(entry, str) else None


def _with_files(manifest: dict[str, Any], directory: Path) -> dict[str, Any]:
    files = manifest.get("files") or {}
    return {
        role: None if file_name(v) is None else file_info(directory, str(file_name(v)))
        for role, v in files.items()
    }


def finish_manifest(
    manifest: dict[str, Any],
    *,
    end_time_s: float,
    outcome: dict[str, Any],
    stats: dict[str, Any],
    directory: Path | None = None,
    complete: bool = False,
    cut: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A copy of ``manifest`` completed with end time, outcome, writer statistics, the
    ``complete`` flag, ``cut`` and (given ``directory``) each file's size and sha256."""
    done = dict(manifest)
    done.update(
        end_time=iso_utc(end_time_s),
        end_time_s=end_time_s,
        outcome=outcome,
        stats=stats,
        complete=bool(complete),
        cut=cut,
    )
    if directory is not None:
        done["files"] = _with_files(manifest, Path(directory))
    return done


def writer_alive(manifest: dict[str, Any]) -> bool:
    """True when the process that opened the recording runs on this host (still writing)."""
    w = manifest.get("writer") or {}
    pid = w.get("pid")
    if not isinstance(pid, int) or w.get("host") != socket.gethostname():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def needs_cut_mark(manifest: dict[str, Any]) -> bool:
    """An opening manifest (format >= 2) whose writer is gone: the session was killed."""
    return (
        int(manifest.get("format_version", 1) or 1) >= 2
        and manifest.get("end_time_s") is None
        and manifest.get("cut") is None
        and not writer_alive(manifest)
    )


def mark_cut(directory: Path, manifest: dict[str, Any], cut: dict[str, Any]) -> dict[str, Any]:
    """Record in ``manifest.json`` that the session was cut, and where (best effort: a
    read-only folder keeps its file and the caller still gets the marked copy)."""
    done = dict(manifest)
    done.update(complete=False, cut=cut, files=_with_files(manifest, Path(directory)))
    try:
        write_manifest(directory, done)
    except RecordingError:
        pass  # reading a cut recording must not need write access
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
