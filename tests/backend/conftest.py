"""Shared fixtures: engines on the real MuJoCo simulator."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.presets import method_config


def build_engine(
    robot: str = "endowrist5",
    scene: str = "free",
    *,
    seed: int = 0,
    render: bool = False,
    method: str = "paper",
    config: EngineConfig | None = None,
) -> SessionEngine:
    """A lockstep engine on the simulator (the caller closes it)."""
    factory = sim_factory(SimOptions(render=render))
    parts = factory(robot, scene, seed)
    cfg = method_config(method, robot, len(parts.arm.joint_names))
    return SessionEngine(parts, cfg, config or EngineConfig(method=method), factory=factory)


def ready(engine: SessionEngine, source: str = "test") -> None:
    """Enable and home."""
    res = engine.submit_wait(c.Enable(home=True, source=source))
    assert res.ok, res.message


@pytest.fixture
def engine_factory() -> Iterator:
    made: list[SessionEngine] = []

    def make(*args, **kwargs) -> SessionEngine:
        e = build_engine(*args, **kwargs)
        made.append(e)
        return e

    yield make
    for e in made:
        e.close()
