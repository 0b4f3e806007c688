"""Strict JSON for every ``--json`` output: one object, parseable by any JSON reader.

Python's :func:`json.dumps` writes ``NaN`` and ``Infinity`` for non-finite floats, which
the JSON standard does not have (``jq``, JavaScript's ``JSON.parse`` and most other
readers reject them). A measurement that does not exist (no frames tracked, no step
converged) is written as ``null`` instead.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float, at any depth of dicts, lists and tuples, None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of ``value`` with non-finite floats as null (``allow_nan=False``)."""
    default = kwargs.pop("default", None)

    def encode(obj: Any) -> Any:  # numpy scalars and other objects: through ``default``
        out = default(obj) if default is not None else _plain(obj)
        return finite_or_none(out)

    return json.dumps(finite_or_none(value), allow_nan=False, default=encode, **kwargs)


def _plain(obj: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (else a TypeError, as json's)."""
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")
