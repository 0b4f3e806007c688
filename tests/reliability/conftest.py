"""Engines on the real simulator with fault injectors in front of the real source and arm."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState, StepRecord
from app.backend.session.factory import SimOptions, sim_parts
from app.backend.session.presets import method_config

from .faults import FaultyArm, FaultySource

SRC = "test"


def build(
    robot: str = "endowrist5",
    scene: str = "free",
    *,
    seed: int = 0,
    render: bool = False,
    method: str = "paper",
    config: EngineConfig | None = None,
) -> SessionEngine:
    """A lockstep engine whose source is a :class:`FaultySource` and arm a :class:`FaultyArm`."""
    parts = sim_parts(robot, scene, seed, SimOptions(render=render))
    parts.source = FaultySource(parts.source, parts.roles["tip"], seed)
    parts.arm = FaultyArm(parts.arm)
    cfg = method_config(method, robot, len(parts.arm.joint_names))
    return SessionEngine(parts, cfg, config or EngineConfig(method=method))


@pytest.fixture
def make() -> Iterator[Any]:
    made: list[SessionEngine] = []

    def factory(*args: Any, **kwargs: Any) -> SessionEngine:
        e = build(*args, **kwargs)
        made.append(e)
        return e

    yield factory
    for e in made:
        e.close()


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
