"""Progress bars of the long benchmarks: one library (tqdm), always on stderr, so that stdout
stays the one JSON object of ``--json``."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def bar(total: int | float, desc: str, unit: str = "run") -> Any:
    """A tqdm bar on stderr (update it with ``.update(n)``, close it or use it in ``with``)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, unit=unit, dynamic_ncols=True)


def track(
    items: Iterable[T], desc: str, total: int | None = None, unit: str = "run"
) -> Iterator[T]:
    """``items`` under a bar on stderr (print results meanwhile with :func:`note`)."""
    seq = list(items) if total is None else items
    n = len(seq) if total is None else total  # type: ignore[arg-type]
    with bar(n, desc, unit) as b:
        for item in seq:
            yield item
            b.update(1)


def note(text: str) -> None:
    """A line above the bars (tqdm.write keeps the bars intact), on stderr."""
    from tqdm import tqdm

    tqdm.write(text, file=sys.stderr)
