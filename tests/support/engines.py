"""Session engines on the real MuJoCo simulator, for every test package."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.parts import SessionParts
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
    wrap: Callable[[SessionParts], SessionParts] | None = None,
) -> SessionEngine:
    """A lockstep engine on the simulator with the ``method``'s preset (the caller closes it).

    Args:
        wrap: changes the parts before the engine gets them (e.g. fault injectors in front of
            the arm and the source); such an engine cannot rebuild its session.
    """
    factory = sim_factory(SimOptions(render=render))
    parts = factory(robot, scene, seed)
    if wrap is not None:
        parts = wrap(parts)
    cfg = method_config(method, robot, len(parts.arm.joint_names))
    engine_cfg = config or EngineConfig(method=method)
    return SessionEngine(parts, cfg, engine_cfg, factory=None if wrap is not None else factory)


def engines(build: Callable[..., SessionEngine] = build_engine) -> Iterator[Any]:
    """A fixture body: yields ``make(*args, **kwargs)`` and closes what it made afterwards."""
    made: list[SessionEngine] = []

    def make(*args: Any, **kwargs: Any) -> SessionEngine:
        e = build(*args, **kwargs)
        made.append(e)
        return e

    yield make
    for e in made:
        e.close()


def ready(engine: SessionEngine, source: str = "test") -> None:
    """Enable and home."""
    res = engine.submit_wait(c.Enable(home=True, source=source))
    assert res.ok, res.message
