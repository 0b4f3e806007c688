"""``session.mcap``: the durable record, written incrementally and crash-safe.

Chunks are closed and the file flushed at least every ``flush_interval_s`` (0.2 s) while
data is pending, so after a SIGKILL everything up to the last flush reads back with
:func:`app.backend.recording.mcap_read.iter_messages`. :meth:`McapSessionWriter.finish`
writes the summary and footer (standard readers then seek by index).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import IO, Any

from mcap_ros2.writer import Writer as Ros2Writer

from app.backend.recording import msgdefs as md
from app.backend.recording.encode import Outgoing, to_ns
from app.backend.recording.errors import RecordingError
from app.backend.recording.meta import SessionMeta

#: Name of the metadata record holding the session meta (string values only).
META_RECORD = "session"
#: Attachment holding the exact session meta as JSON.
META_ATTACHMENT = "session_meta.json"
#: Attachment holding the resolved configuration as JSON.
CONFIG_ATTACHMENT = "config.json"


class _FlushableWriter(Ros2Writer):
    """mcap-ros2-support's writer plus ``flush()``: close the open chunk and flush the file."""

    def flush(self) -> None:
        self._writer.flush()


def _metadata_strings(meta: SessionMeta) -> dict[str, str]:
    d = meta.to_dict()
    out = {
        k: v if isinstance(v, str) else json.dumps(v)
        for k, v in d.items()
        if k not in ("config", "scene_text")
    }
    out["config_attachment"] = CONFIG_ATTACHMENT
    return out


class McapSessionWriter:
    """Writes one session's MCAP: schemas, metadata, attachments, then messages."""

    def __init__(
        self,
        path: Path,
        meta: SessionMeta,
        *,
        flush_interval_s: float = 0.2,
        chunk_size: int = 1 << 20,
    ) -> None:
        """Create ``path`` and write header, metadata and attachments (then flush).

        Raises:
            RecordingError: the file cannot be created or written (folder missing or read-only,
                disk full); nothing is left half-open.
        """
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        self._schemas: dict[str, Any] = {}
        self._last_flush = time.monotonic()
        self._dirty = False
        self.flushes = 0
        """Flushes after the header (each closes a chunk)."""
        self.flush_s_total = 0.0
        """Time spent in those flushes (compressing the chunk, writing it), s."""
        self.flush_s_max = 0.0
        """Longest of them, s."""
        self._file: IO[bytes] | None = None
        try:
            self._file = open(self.path, "wb")  # closed in finish() or abort()
            self._w = _FlushableWriter(self._file, chunk_size=chunk_size)
            self._w.add_metadata(META_RECORD, _metadata_strings(meta))
            t_ns = to_ns(meta.start_time_s)
            meta_json = json.dumps(meta.to_dict(), allow_nan=True).encode()
            self._w.add_attachment(t_ns, t_ns, META_ATTACHMENT, "application/json", meta_json)
            self._w.add_attachment(
                t_ns,
                t_ns,
                CONFIG_ATTACHMENT,
                "application/json",
                json.dumps(meta.config, allow_nan=True, indent=1).encode(),
            )
            if meta.scene_text:
                self._w.add_attachment(
                    t_ns, t_ns, meta.scene_file_name, "text/plain", meta.scene_text.encode()
                )
            self._w.flush()
        except OSError as exc:
            self.abort()
            raise RecordingError(f"cannot write {self.path}: {exc.strerror or exc}") from exc

    def _schema(self, typ: md.MsgType) -> Any:
        sch = self._schemas.get(typ.name)
        if sch is None:
            sch = self._schemas[typ.name] = self._w.register_msgdef(typ.name, typ.definition)
        return sch

    def write(self, out: Outgoing) -> None:
        """Write one message (raises ``OSError`` on a full disk; the caller counts it)."""
        self._w.write_message(
            out.topic,
            self._schema(out.type),
            out.message,
            log_time=out.log_time_ns,
            publish_time=out.log_time_ns,
            sequence=out.sequence & 0xFFFFFFFF,
        )
        self._dirty = True

    def flush(self) -> None:
        """Close the open chunk and push it to the OS (not fsync: a process crash is covered)."""
        t0 = time.perf_counter()
        self._w.flush()
        dt = time.perf_counter() - t0
        self.flushes += 1
        self.flush_s_total += dt
        self.flush_s_max = max(self.flush_s_max, dt)
        self._last_flush = time.monotonic()
        self._dirty = False

    def flush_if_due(self, now: float | None = None) -> bool:
        """Flush when data is pending and ``flush_interval_s`` has passed; True if it flushed."""
        now = time.monotonic() if now is None else now
        if self._dirty and now - self._last_flush >= self.flush_interval_s:
            self.flush()
            return True
        return False

    def finish(self) -> None:
        """Write summary and footer, fsync and close; idempotent."""
        if self._file is None:
            return
        try:
            self._w.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self.abort()

    def abort(self) -> None:
        """Close the file without a footer (after a write error); idempotent."""
        f, self._file = self._file, None
        if f is not None:
            try:
                f.close()
            except OSError:
                pass  # the data that could not be written is already counted as lost
