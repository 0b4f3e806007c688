"""Engines on the real simulator with fault injectors in front of the real source and arm."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from app.backend.engine import SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.parts import SessionParts
from app.backend.engine.telemetry import EngineState, StepRecord
from tests.support.engines import build_engine, engines

from .faults import FaultyArm, FaultySource

SRC = "test"


def with_faults(parts: SessionParts, seed: int) -> SessionParts:
    """A :class:`FaultySource` in front of the source and a :class:`FaultyArm` of the arm."""
    parts.source = FaultySource(parts.source, parts.roles["tip"], seed)
    parts.arm = FaultyArm(parts.arm)
    return parts


def build(*args: Any, seed: int = 0, **kwargs: Any) -> SessionEngine:
    """A lockstep engine on the simulator behind the fault injectors (see :func:`build_engine`)."""
    return build_engine(*args, seed=seed, wrap=lambda p: with_faults(p, seed), **kwargs)


@pytest.fixture
def make() -> Iterator[Any]:
    yield from engines(build)


def ok(engine: SessionEngine, cmd: c.Command) -> None:
    res = engine.submit_wait(cmd)
    assert res.ok, res.message


def start(engine: SessionEngine, target: tuple[float, float] | None = None) -> None:
    """Enable, home, aim at ``target`` (or a reachable one from the seed) and start."""
    ok(engine, c.Enable(home=True, source=SRC))
    if target is None:
        target = engine.parts.world.sample_target(np.random.default_rng(5))
    ok(engine, c.SetTarget(u=float(target[0]), v=float(target[1]), source=SRC))
    ok(engine, c.Start(source=SRC))


def run(engine: SessionEngine, steps: int, until: Any = None) -> list[StepRecord]:
    out = []
    for _ in range(steps):
        out.append(engine.step())
        if until is not None and until(out[-1]):
            break
    return out


def converged(rec: StepRecord) -> bool:
    return rec.state is EngineState.CONVERGED


def events(recs: list[StepRecord], kind: str | None = None) -> list[Any]:
    return [e for r in recs for e in r.events if kind is None or e.kind == kind]


def moving(recs: list[StepRecord]) -> bool:
    return any(np.any(r.dtheta != 0) for r in recs)


def held(recs: list[StepRecord]) -> bool:
    return all(np.all(r.dtheta == 0) for r in recs)
