"""The unreachable-goal watchdog (default 15 s window): never holds a goal the robot reaches,
still holds one beyond the workspace within the window (lockstep, deterministic)."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine.telemetry import EngineState

from .conftest import converged, events, run, start

WINDOW_STEPS = 225  # 15 s at 15 Hz


def last_progress_step(recs, progress: float = 0.05) -> int:
    """Index of the last record whose EDE beat the best so far by ``progress``."""
    best, at = np.inf, 0
    for k, r in enumerate(recs):
        if r.ede < best * (1.0 - progress):
            best, at = r.ede, k
    return at


@pytest.mark.parametrize(
    ("robot", "scene", "seed"),
    [("cm3", "free", 0), ("cm3", "rigid_flat", 1), ("endowrist5", "rigid_flat", 2)],
)
def test_a_reachable_goal_is_never_held_as_unreachable(make, robot, scene, seed):
    engine = make(robot, scene, seed=seed, method="ddpmi")
    start(engine, target=engine.parts.world.sample_target(np.random.default_rng([seed, 11])))
    recs = run(engine, 1500, converged)
    assert not events(recs, "unreachable")
    assert recs[-1].state is EngineState.CONVERGED, f"EDE {recs[-1].ede:.2f}"


@pytest.mark.parametrize(("robot", "target"), [("cm3", (160.0, 215.0)), ("endowrist5", (2.0, 2.0))])
def test_a_goal_beyond_the_workspace_is_held_within_the_window(make, robot, target):
    engine = make(robot, "free", seed=3, method="ddpmi")
    start(engine, target=target)
    recs = run(engine, 900, lambda r: r.state is EngineState.PAUSED)
    (ev,) = events(recs, "unreachable")
    assert engine.state is EngineState.PAUSED and ev.data["ede"] > 10
    held_at = next(k for k, r in enumerate(recs) if r.state is EngineState.PAUSED)
    assert held_at - last_progress_step(recs) <= WINDOW_STEPS + 1
