"""Command-line parsing for every ``ddpmi`` command: tyro with help text in plain words.

Docstrings in this code base use reStructuredText markup (double backticks, ``:class:`x```
roles); tyro would print that markup literally. :func:`parse` renders it as single
backticks, in the description and in every option's help.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import tyro
from tyro import _docstrings

T = TypeVar("T")

_ROLE = re.compile(r":(?:class|func|data|mod|meth|attr|obj|exc|py:\w+):`~?([^`]+)`")
_LITERAL = re.compile(r"``(.+?)``", re.DOTALL)


def plain(text: str | None) -> str | None:
    """``text`` with RST literals and roles as single-backtick code."""
    if text is None:
        return None
    return _LITERAL.sub(r"`\1`", _ROLE.sub(r"`\1`", text))


def _plain_result(fn: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return plain(fn(*args, **kwargs))

    wrapper.__ddpmi_plain__ = True  # type: ignore[attr-defined]
    return wrapper


def _install() -> None:
    """Route tyro's docstring look-ups through :func:`plain` (once per process)."""
    for name in ("get_field_docstring", "get_callable_description"):
        fn = getattr(_docstrings, name)
        if not getattr(fn, "__ddpmi_plain__", False):
            setattr(_docstrings, name, _plain_result(fn))


def parse(
    cls: Callable[..., T], argv: Sequence[str] | None, prog: str, description: str | None = None
) -> T:
    """``tyro.cli(cls)`` on ``argv`` with plain help text (exits 2 on bad arguments)."""
    _install()
    args = None if argv is None else list(argv)
    return tyro.cli(cls, args=args, prog=prog, description=plain(description))
