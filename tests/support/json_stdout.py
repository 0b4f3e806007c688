"""What a ``--json`` command printed on stdout: exactly one strict JSON object."""

from __future__ import annotations

import json
from typing import Any


def one_json_object(stdout: str) -> dict[str, Any]:
    """The single JSON object on ``stdout`` (strict JSON: no NaN or Infinity); fails on
    anything else, e.g. nothing, two objects or a half-printed one."""

    def refuse(token: str) -> None:
        raise ValueError(f"not JSON: {token}")

    text = stdout.strip()
    obj, end = json.JSONDecoder(parse_constant=refuse).raw_decode(text)
    assert end == len(text), f"more than one JSON object on stdout: {text[end : end + 200]!r}"
    assert isinstance(obj, dict), obj
    return obj


def json_error(stdout: str, exit_code: int = 2) -> str:
    """The ``error`` of a failed ``--json`` command's one object (checking its exit code)."""
    obj = one_json_object(stdout)
    assert set(obj) == {"error", "exit_code"} and obj["exit_code"] == exit_code, obj
    return str(obj["error"])
