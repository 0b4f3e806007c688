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
) -> rr.RecordingStream:
    """A new recording (fresh id) teed to ``rrd_path`` and to the live server at ``live_uri``.

    Args:
        meta: the session (stored as recording properties).
        cfg: logger settings (batcher tick, application id).
        rrd_path: the ``.rrd`` file to write, or None.
        live_uri: ``rerun+http://…/proxy`` of the live server, or None.
        name: the recording's display name (the recording folder's name).

    Returns:
        The stream; keep a reference until :func:`close_session_stream`.
    """
    rec = rr.RecordingStream(
        cfg.application_id,
        recording_id=uuid.uuid4(),
        batcher_config=rr.ChunkBatcherConfig(flush_tick=cfg.flush_tick_s),
    )
    sinks: list[object] = []
    if rrd_path is not None:
        sinks.append(rr.FileSink(str(rrd_path)))
    if live_uri is not None:
        sinks.append(rr.GrpcSink(live_uri))
    rec.set_sinks(*sinks, default_blueprint=default_blueprint())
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
