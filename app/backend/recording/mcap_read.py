"""Read ``session.mcap`` back, also when it was cut short by a crash.

Standard readers need the summary and footer that only a clean close writes. This reader
walks the records from the start (chunks decompressed one by one), decodes ROS 2 messages
with ``mcap-ros2-support`` and stops at the first damaged or truncated record, reporting
where and why: after a SIGKILL it returns everything up to the last flushed chunk.
"""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from app.backend.recording.errors import RecordingDamagedError, RecordingMissingError

_MAGIC = b"\x89MCAP0\r\n"


class McapMessage(NamedTuple):
    """One decoded message."""

    topic: str
    """Channel topic."""
    log_time_ns: int
    """MCAP log time, ns."""
    sequence: int
    """MCAP sequence number (the control step for per-step messages)."""
    msg: Any
    """The decoded ROS 2 message (attribute access, e.g. ``msg.header.stamp.sec``)."""


@dataclasses.dataclass
class McapScan:
    """What a linear pass over an MCAP file found."""

    messages: list[McapMessage]
    """Decoded messages of the requested topics, in file order."""
    metadata: dict[str, dict[str, str]]
    """Metadata records by name."""
    attachments: dict[str, bytes]
    """Attachment data by name."""
    topics: dict[str, str]
    """Every channel seen: topic -> schema name."""
    complete: bool
    """True when the footer was reached (the file was closed properly)."""
    problem: str | None
    """Why reading stopped early (truncation, damage), or None."""
    readable_bytes: int = 0
    """Bytes from the start up to the end of the last record read whole."""
    file_bytes: int = 0
    """Size of the file, bytes."""


def check_magic(path: Path) -> None:
    """Raise a clear error unless ``path`` exists and starts with the MCAP magic."""
    if not path.is_file():
        raise RecordingMissingError(f"{path} is missing")
    with open(path, "rb") as f:
        head = f.read(len(_MAGIC))
    if head != _MAGIC:
        what = "is empty" if not head else "is not an MCAP file (bad magic bytes)"
        raise RecordingDamagedError(f"{path} {what}")


def scan(
    path: str | Path,
    topics: Iterable[str] | None = None,
    *,
    decode: Callable[[str], bool] | None = None,
) -> McapScan:
    """Read every record of ``path`` up to the end or the first damaged record.

    Args:
        path: the ``.mcap`` file.
        topics: keep only these topics' messages (None: all).
        decode: optional predicate on the topic; messages for which it is False are kept
            undecoded (``msg`` is the raw CDR ``bytes``).

    Returns:
        The scan; ``complete`` tells whether the file was closed properly.

    Raises:
        RecordingMissingError: the file does not exist.
        RecordingDamagedError: it is not an MCAP file at all.
    """
    path = Path(path)
    check_magic(path)
    wanted = None if topics is None else set(topics)
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Callable[[bytes], Any] | None] = {}
    out = McapScan([], {}, {}, {}, False, None, file_bytes=path.stat().st_size)
    with open(path, "rb") as f:
        records = StreamReader(f, skip_magic=False, validate_crcs=True).records
        try:
            for rec in records:
                out.readable_bytes = f.tell()
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                    sch = schemas.get(rec.schema_id)
                    out.topics[rec.topic] = sch.name if sch else ""
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None or (wanted is not None and ch.topic not in wanted):
                        continue
                    msg: Any = rec.data
                    if decode is None or decode(ch.topic):
                        dec = decoders.get(ch.id)
                        if ch.id not in decoders:
                            dec = decoders[ch.id] = factory.decoder_for(
                                ch.message_encoding, schemas.get(ch.schema_id)
                            )
                        msg = dec(rec.data) if dec is not None else rec.data
                    out.messages.append(McapMessage(ch.topic, rec.log_time, rec.sequence, msg))
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    out.attachments[rec.name] = bytes(rec.data)
                elif isinstance(rec, Footer):
                    out.complete = True
        except (EndOfFile, struct.error, EOFError) as exc:
            out.problem = _cut_message(path, out, exc)
        except (McapError, ValueError, KeyError) as exc:
            out.problem = (
                f"{path} is damaged after byte {out.readable_bytes} of {out.file_bytes} "
                f"({type(exc).__name__}: {exc or 'no detail'}); kept the "
                f"{len(out.messages)} messages in its first {out.readable_bytes} bytes"
            )
        except Exception as exc:  # zstd errors have no common base class
            if type(exc).__module__.split(".")[0] not in ("zstandard", "zstd", "lz4"):
                raise
            out.problem = (
                f"{path} is damaged: a compressed chunk after byte {out.readable_bytes} "
                f"({exc}); kept the {len(out.messages)} messages in its first "
                f"{out.readable_bytes} bytes"
            )
    out.complete = out.complete and out.problem is None  # footer read, and the magic after it
    if not out.complete and out.problem is None:
        out.problem = f"{path} has no footer (the writer did not close it)"
    return out


def _cut_message(path: Path, out: McapScan, exc: BaseException) -> str:
    """What a file that ends inside a record means, in words (``EndOfFile`` has none)."""
    detail = str(exc).strip()
    why = f" ({type(exc).__name__}: {detail})" if detail else ""
    where = (
        f"ends inside a record at byte {out.file_bytes}{why}"
        if out.readable_bytes < out.file_bytes
        else f"ends after {out.file_bytes} bytes without its summary and footer"
    )
    return (
        f"{path} is cut: it {where}, so the session was not closed (process killed, power "
        f"lost or disk full); kept the {len(out.messages)} messages in its first "
        f"{out.readable_bytes} bytes (up to the last chunk flushed)"
    )
