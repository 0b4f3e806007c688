"""The viewer-state decoder of ``ddpmi bench rerun`` reads the fields it needs from an encoded
``GetStateResponse`` (built here with a minimal protobuf encoder, field numbers as in
rerun-sdk 0.41's viewer_control.proto)."""

from __future__ import annotations

import pytest

from app.bench.viewer_state import fields, parse_viewer_state


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _int(number: int, value: int) -> bytes:
    return _varint(number << 3) + _varint(value) if value else b""  # proto3: 0 is not sent


def _msg(number: int, body: bytes | str) -> bytes:
    data = body.encode() if isinstance(body, str) else body
    return _varint(number << 3 | 2) + _varint(len(data)) + data


def _timeline(name: str, start: int, end: int) -> bytes:
    return _msg(2, _msg(1, _msg(1, name)) + _int(2, 1) + _msg(3, _int(1, start) + _int(2, end)))


def _recording(store: str, cursor: int, end: int) -> bytes:
    body = _msg(1, store) + _timeline("log_time", 10**18, 10**18 + 5) + _timeline("step", 0, end)
    body += _msg(3, _msg(1, _msg(1, "step")) + _int(2, 1) + _msg(3, _int(1, cursor)))
    return _msg(3, body + _msg(4, "about:recording"))


def test_the_shown_recording_its_cursor_and_received_range_are_read() -> None:
    live = "Recording:ddpmi_console:ddpmi-live-server"
    session = "Recording:ddpmi_console:50ae0907"
    buf = (
        _msg(1, "about:recording?x")
        + _msg(2, session)
        + _recording(live, 0, 0)
        + _recording(session, 196, 889)
        + _msg(6, "0.41.0")
    )
    state = parse_viewer_state(buf)
    assert state.active == session and set(state.recordings) == {live, session}
    shown = state.shown
    assert shown is not None
    assert (shown.cursor_timeline, shown.cursor) == ("step", 196)
    assert shown.timelines["step"].end == 889 and shown.timelines["step"].start == 0
    assert shown.timelines["log_time"].start == 10**18
    assert state.recordings[live].cursor == 0  # a zero is absent on the wire: read as 0


def test_an_empty_viewer_shows_nothing() -> None:
    state = parse_viewer_state(b"")
    assert state.active is None and state.shown is None and not state.recordings


def test_a_truncated_message_is_refused() -> None:
    with pytest.raises(ValueError, match="truncated"):
        fields(_msg(2, "Recording:abc")[:-3])
