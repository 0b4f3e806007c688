"""Shared fixtures: engines on the real MuJoCo simulator."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support.engines import build_engine, engines, ready

__all__ = ["build_engine", "ready"]


@pytest.fixture
def engine_factory() -> Iterator:
    yield from engines()
