"""Open one session's Rerun stream: a ``.rrd`` file and/or the live server, with metadata."""

from __future__ import annotations

import uuid
from pathlib import Path

import rerun as rr

from app.backend.recording.meta import SessionMeta
from app.backend.rerun_log.blueprint import default_blueprint
from app.backend.rerun_log.config import RerunLogConfig


def open_session_stream(
    meta: SessionMeta,
    cfg: RerunLogConfig,
    *,
    rrd_path: Path | None,
    live_uri: str | None,
    name: str,
    recording_id: uuid.UUID | None = None,
    flush_tick_s: float | None = None,
) -> rr.RecordingStream:
    """A recording teed to ``rrd_path`` and to the live server at ``live_uri``.

    Args:
        meta: the session (stored as recording properties).
        cfg: logger settings (batcher tick, application id).
        rrd_path: the ``.rrd`` file to write, or None.
        live_uri: ``rerun+http://…/proxy`` of the live server, or None.
        name: the recording's display name (the recording folder's name).
        recording_id: the recording's id (a fresh one when None); the thinned live stream
            and the file's stream of one session share it.
        flush_tick_s: batcher tick, s (``cfg.flush_tick_s`` when None).

    Returns:
        The stream; keep a reference until :func:`close_session_stream`.
    """
    tick = cfg.flush_tick_s if flush_tick_s is None else flush_tick_s
    rec = rr.RecordingStream(
        cfg.application_id,
        recording_id=recording_id or uuid.uuid4(),
        batcher_config=rr.ChunkBatcherConfig(flush_tick=tick),
    )
    sinks: list[object] = []
    if rrd_path is not None:
        # No footer while streaming: a footer keeps per-chunk metadata in memory for the
        # whole session (~2 kB per control step, +116 MB over a one-hour soak). The file is
        # a valid RRD without it, and `optimize_rrd` at close writes it with a footer.
        sinks.append(rr.FileSink(str(rrd_path), write_footer=False))
    if live_uri is not None:
        sinks.append(rr.GrpcSink(live_uri))
    rec.set_sinks(*sinks)
    # Sent, not only offered as default: a viewer that already shows another layout for
    # this application id would otherwise keep it (and open on the "time" timeline).
    res = meta.config.get("resolution") if isinstance(meta.config, dict) else None
    rec.send_blueprint(
        default_blueprint(tuple(res) if res else None), make_active=True, make_default=True
    )
    rec.send_recording_name(name)
    props = {
        "robot": meta.robot,
        "scene": meta.scene,
        "seed": meta.seed,
        "method": meta.method,
        "arm": meta.arm_namespace,
        "rerun_sdk": rr.__version__,
    }
    rec.send_property("session", rr.AnyValues(**props))
    return rec


def close_session_stream(rec: rr.RecordingStream, timeout_s: float = 5.0) -> None:
    """Flush and detach every sink (writes the ``.rrd`` footer)."""
    try:
        rec.flush(timeout_sec=timeout_s)
    finally:
        rec.disconnect()


def rrd_content(path: Path) -> tuple[dict[str, int], frozenset[str]]:
    """What an ``.rrd`` holds: temporal rows per entity and the entities with static data.

    Raises:
        ValueError: the file cannot be read as an RRD.
    """
    import warnings

    import rerun.chunk

    rows: dict[str, int] = {}
    static: set[str] = set()
    try:
        with warnings.catch_warnings():  # "no footer": a live file is read by a full scan
            warnings.simplefilter("ignore")
            reader = rerun.chunk.RrdReader(path)
        for chunk in reader.stream():
            if chunk.is_static:
                static.add(chunk.entity_path)
            else:
                rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    except Exception as exc:  # noqa: BLE001 - rerun raises RuntimeError/ValueError/OSError
        raise ValueError(f"{path.name}: {exc}") from exc
    return rows, frozenset(static)


def optimize_rrd(path: Path, timeout_s: float = 300.0) -> str | None:
    """Compact ``path`` in place with ``rerun rrd optimize`` (atomic: temp file + rename).

    A live session writes many small chunks (one per batcher tick and entity); compaction
    makes the file ~2-3x smaller and keeps every row, the blueprint and the footer. The
    binary's exit status is checked, and so is its result: the compacted file must hold the
    same entities and rows as the original (``rerun rrd optimize`` exits 0 and writes an
    empty file for input it cannot read), else the original is kept.

    Returns:
        None on success, else why it was left as written.
    """
    import os
    import subprocess

    from app.backend.rerun_log.cli import RerunCliMissing, rerun_binary, rerun_env

    tmp = path.with_name(path.name + ".optimizing")
    try:
        try:
            before = rrd_content(path)
        except ValueError as exc:
            return f"not optimized: the file does not read back as an RRD ({exc})"
        cmd = [rerun_binary(), "rrd", "optimize", str(path), "-o", str(tmp)]
        res = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout_s, env=rerun_env(), check=False
        )
        if res.returncode != 0 or not tmp.is_file():
            tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["no output"]
            return f"rerun rrd optimize failed (exit {res.returncode}): {tail[0]}"
        try:
            after = rrd_content(tmp)
        except ValueError as exc:
            return f"rerun rrd optimize wrote an unreadable file ({exc})"
        if after != before or not before[0]:
            n0, n1 = sum(before[0].values()), sum(after[0].values())
            return (
                f"rerun rrd optimize changed the content ({n0} rows in {len(before[0])} "
                f"entities -> {n1} in {len(after[0])})"
            )
        os.replace(tmp, path)
        return None
    except (OSError, subprocess.TimeoutExpired, RerunCliMissing) as exc:
        return f"rerun rrd optimize failed: {exc}"
    finally:
        tmp.unlink(missing_ok=True)
