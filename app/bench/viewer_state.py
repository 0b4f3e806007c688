"""What the Rerun web viewer shows: its ``GetStateResponse``, decoded without a proto compiler.

The viewer page that ``rerun --serve-web`` serves keeps its ``WebHandle`` in
``window._handle``; ``_handle.viewer_state()`` returns the Viewer Control API's encoded
``GetStateResponse`` (rerun-sdk 0.41; the Python mirror of its fields is
``rerun.experimental.ViewerState``). Only the few fields the benchmark needs are read, by
their numbers in that message (proto3: a zero is not on the wire, so it reads as 0):

* ``GetStateResponse``: 2 ``active_recording`` (store id), 3 ``recordings`` (repeated);
* ``Recording``: 1 ``store_id``, 2 ``timelines`` (repeated), 3 the time cursor;
* ``Timeline``: 1 name (``{1: str}``), 3 range ``{1: start, 2: end}``;
* cursor: 1 timeline name (``{1: str}``), 3 time ``{1: int}``.
"""

from __future__ import annotations

from typing import NamedTuple

#: ``(field number, wire type, value)``; value is an int or the raw bytes (wire type 2).
Field = tuple[int, int, "int | bytes"]


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def fields(buf: bytes) -> list[Field]:
    """The top-level fields of one protobuf message, in wire order.

    Raises:
        ValueError: a wire type this decoder does not know (groups), or truncated input.
    """
    out: list[Field] = []
    i = 0
    try:
        while i < len(buf):
            tag, i = _varint(buf, i)
            number, wire = tag >> 3, tag & 7
            value: int | bytes
            if wire == 0:
                value, i = _varint(buf, i)
            elif wire in (1, 5):
                size = 8 if wire == 1 else 4
                value, i = int.from_bytes(buf[i : i + size], "little"), i + size
            elif wire == 2:
                size, i = _varint(buf, i)
                value, i = bytes(buf[i : i + size]), i + size
            else:
                raise ValueError(f"unsupported protobuf wire type {wire}")
            out.append((number, wire, value))
    except IndexError as exc:
        raise ValueError("truncated protobuf message") from exc
    if i != len(buf):
        raise ValueError("truncated protobuf message")
    return out


def _first(buf: bytes, number: int) -> int | bytes | None:
    return next((v for n, _, v in fields(buf) if n == number), None)


def _int(buf: bytes, number: int) -> int:
    v = _first(buf, number)
    return v if isinstance(v, int) else 0


def _bytes(buf: bytes, number: int) -> bytes:
    v = _first(buf, number)
    return v if isinstance(v, bytes) else b""


def _name(buf: bytes) -> str:
    """A ``{1: str}`` timeline name."""
    return _bytes(buf, 1).decode("utf-8", "replace")


class TimelineRange(NamedTuple):
    """The times one timeline of a recording holds in the viewer."""

    start: int
    """First time (sequence number, or ns for timestamps)."""
    end: int
    """Last time the viewer has received."""


class RecordingState(NamedTuple):
    """One recording open in the viewer."""

    store_id: str
    """``Recording:<application id>:<recording id>``."""
    timelines: dict[str, TimelineRange]
    """Timeline name -> range received so far."""
    cursor_timeline: str | None
    """The timeline the time cursor is on."""
    cursor: int | None
    """Where the cursor is on it (what the views show)."""


class ViewerState(NamedTuple):
    """The part of the viewer's state the lag benchmark reads."""

    active: str | None
    """Store id of the recording on screen."""
    recordings: dict[str, RecordingState]
    """Store id -> its state."""

    @property
    def shown(self) -> RecordingState | None:
        """The recording on screen."""
        return self.recordings.get(self.active) if self.active else None


def _recording(buf: bytes) -> RecordingState:
    timelines: dict[str, TimelineRange] = {}
    cursor_timeline: str | None = None
    cursor: int | None = None
    for number, _, value in fields(buf):
        if not isinstance(value, bytes):
            continue
        if number == 2:
            rng = _bytes(value, 3)
            timelines[_name(_bytes(value, 1))] = TimelineRange(_int(rng, 1), _int(rng, 2))
        elif number == 3:
            cursor_timeline = _name(_bytes(value, 1)) or None
            cursor = _int(_bytes(value, 3), 1)
    store = _bytes(buf, 1).decode("utf-8", "replace")
    return RecordingState(store, timelines, cursor_timeline, cursor)


def parse_viewer_state(buf: bytes) -> ViewerState:
    """Decode an encoded ``GetStateResponse`` (see the module docstring).

    Raises:
        ValueError: ``buf`` is not a protobuf message.
    """
    recs = [_recording(v) for n, _, v in fields(buf) if n == 3 and isinstance(v, bytes)]
    active = _bytes(buf, 2).decode("utf-8", "replace") or None
    return ViewerState(active, {r.store_id: r for r in recs})
