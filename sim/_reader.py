"""A validating reader for scene tables: every error names the file, the key and the expectation."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


class SceneError(ValueError):
    """A scene file is malformed: the message names the file, the key and what was expected."""

    def __init__(self, file: str, key: str, expected: str, got: Any = None):
        self.file = file
        self.key = key
        self.expected = expected
        got_s = "" if got is None else f", got {got!r}"
        super().__init__(f"{file}: key '{key}': expected {expected}{got_s}")


def deep_merge(base: dict, override: dict) -> dict:
    """``base`` updated recursively by ``override`` (tables merge, everything else replaces)."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


class Reader:
    """Typed access to one TOML table; tracks the dotted key path for messages."""

    def __init__(self, data: dict, file: str, path: str = ""):
        self.data = data
        self.file = file
        self.path = path

    def key(self, name: str) -> str:
        """Dotted path of ``name`` inside this table."""
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, expected: str, got: Any = None) -> SceneError:
        """A :class:`SceneError` for key ``name``."""
        return SceneError(self.file, self.key(name), expected, got)

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Reject keys outside ``allowed`` (catches typos such as ``stifness``)."""
        allowed = set(allowed)
        for k in self.data:
            if k not in allowed:
                raise self.error(k, f"one of {sorted(allowed)} (unknown key)")

    def has(self, name: str) -> bool:
        """True when the key is present."""
        return name in self.data

    def table(self, name: str, required: bool = False) -> Reader:
        """Sub-table ``name`` (empty when absent and not required)."""
        if name not in self.data:
            if required:
                raise self.error(name, "a table")
            return Reader({}, self.file, self.key(name))
        v = self.data[name]
        if not isinstance(v, dict):
            raise self.error(name, "a table", v)
        return Reader(v, self.file, self.key(name))

    def tables(self, name: str) -> list[Reader]:
        """Array of tables ``[[name]]`` (empty when absent)."""
        v = self.data.get(name, [])
        if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
            raise self.error(name, "an array of tables ([[...]])", v)
        return [Reader(t, self.file, f"{self.key(name)}[{i}]") for i, t in enumerate(v)]

    def string(
        self, name: str, default: str | None = None, choices: Iterable[str] | None = None
    ) -> str:
        """A string, optionally one of ``choices``."""
        v = self.data.get(name, default)
        if v is None:
            raise self.error(name, "a string (required)")
        if not isinstance(v, str):
            raise self.error(name, "a string", v)
        if choices is not None and v not in (c := tuple(choices)):
            raise self.error(name, f"one of {list(c)}", v)
        return v

    def boolean(self, name: str, default: bool) -> bool:
        """A boolean."""
        v = self.data.get(name, default)
        if not isinstance(v, bool):
            raise self.error(name, "true or false", v)
        return v

    def number(
        self,
        name: str,
        default: float | None = None,
        lo: float = -math.inf,
        hi: float = math.inf,
        unit: str = "",
    ) -> float:
        """A finite number in ``[lo, hi]``."""
        v = self.data.get(name, default)
        what = f"a number{f' in {unit}' if unit else ''} in [{lo:g}, {hi:g}]"
        if v is None:
            raise self.error(name, what + " (required)")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(name, what, v)
        if not lo <= v <= hi:
            raise self.error(name, what, v)
        return float(v)

    def integer(self, name: str, default: int, lo: int = 0, hi: int = 10**9) -> int:
        """An integer in ``[lo, hi]``."""
        v = self.data.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self.error(name, f"an integer in [{lo}, {hi}]", v)
        return int(v)

    def vector(
        self,
        name: str,
        n: int | tuple[int, ...],
        default: Iterable[float] | None = None,
        lo: float = -math.inf,
        hi: float = math.inf,
        unit: str = "",
    ) -> tuple[float, ...]:
        """A list of ``n`` finite numbers (``n`` may be a tuple of accepted lengths)."""
        v = self.data.get(name, None if default is None else list(default))
        sizes = (n,) if isinstance(n, int) else n
        what = f"a list of {' or '.join(map(str, sizes))} numbers{f' ({unit})' if unit else ''}"
        if lo > -math.inf or hi < math.inf:
            what += f" in [{lo:g}, {hi:g}]"
        if v is None:
            raise self.error(name, what + " (required)")
        ok = isinstance(v, list) and len(v) in sizes
        ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
        ok = ok and all(math.isfinite(x) and lo <= x <= hi for x in v)
        if not ok:
            raise self.error(name, what, v)
        return tuple(float(x) for x in v)

    def strings(self, name: str, default: Iterable[str] | None = None) -> tuple[str, ...]:
        """A list of strings."""
        v = self.data.get(name, None if default is None else list(default))
        if v is None or not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.error(name, "a list of strings", v)
        return tuple(v)


def apply_override(base: dict, over: Reader) -> dict:
    """``base`` with an override table applied: tables merge; ``obstacles`` given as a table
    (``obstacles.<name>``) patches the named obstacles, given as an array replaces them."""
    data = dict(over.data)
    obstacles = data.pop("obstacles", None)
    merged = deep_merge(base, data)
    if isinstance(obstacles, dict):
        return merge_obstacles(merged, over.table("obstacles"))
    if obstacles is not None:
        merged["obstacles"] = obstacles
    return merged


def merge_obstacles(merged: dict, table: Reader) -> dict:
    """``obstacles.<name>`` tables update the obstacle with that name."""
    obstacles = [dict(o) for o in merged.get("obstacles", [])]
    by_name = {o.get("name"): o for o in obstacles}
    for name, patch in table.data.items():
        if name not in by_name or not isinstance(patch, dict):
            raise table.error(
                name, f"a table updating an obstacle named in [[obstacles]] ({list(by_name)})"
            )
        by_name[name].update(deep_merge(by_name[name], patch))
    return {**merged, "obstacles": obstacles}
