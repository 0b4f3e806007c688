"""A marker hidden behind an obstacle: the arm holds, the cause is reported, control resumes
when the marker is seen again, and a loss longer than the timeout is a FAULT.

The occluder is a real obstacle in the scene (a grey plate) that the test moves into the
camera's line of sight to the tip mid-run, as an instrument passing in front of the
endoscope would, and out again.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.backend.session.factory import SimOptions, sim_parts
from app.backend.session.presets import method_config
from sim.obstacles import body_name

OUT_OF_VIEW = (0.3, 0.3, 0.3)

SCENE = """
description = "free space with a movable occluder"
robot = "endowrist5"
[camera]
lookat = [0.009, 0.0, -0.003]
distance_m = 0.042
elevation_deg = 30.0
fovy_deg = 45.0
[[obstacles]]
name = "occluder"
shape = "box"
size = [0.004, 0.0005, 0.004]
pos = [0.3, 0.3, 0.3]
rgba = [0.5, 0.5, 0.5, 1.0]
[target]
contact = "any"
"""


@pytest.fixture
def occluded(tmp_path):
    path = tmp_path / "occluder.toml"
    path.write_text(SCENE)
    parts = sim_parts("endowrist5", str(path), 0, SimOptions(render=True))
    cfg = method_config("paper", "endowrist5", 3)
    engine = SessionEngine(parts, cfg, EngineConfig(tracking_timeout_s=1.0))
    yield engine
    engine.close()


def _move_occluder(world, pos) -> None:
    import mujoco

    bid = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, body_name("occluder"))
    with world.lock:
        world.model.body_pos[bid] = pos
        mujoco.mj_forward(world.model, world.data)


def _line_of_sight_to_tip(world) -> np.ndarray:
    cam = world.pinhole()
    centre = -cam.R.T @ cam.t
    tip = world.marker_positions()[world.feature_indices("tip")[0]]
    return tip + 0.4 * (centre - tip)  # well in front of the robot, on the ray to the tip


def _start(engine) -> None:
    assert engine.submit_wait(c.Enable(source="t")).ok
    assert engine.submit_wait(c.SetTarget(u=60.0, v=60.0, source="t")).ok
    assert engine.submit_wait(c.Start(source="t")).ok


def test_hidden_marker_holds_reports_and_resumes(occluded):
    engine = occluded
    world = engine.parts.world
    _start(engine)
    before = [engine.step() for _ in range(20)]
    assert any(np.any(r.dtheta != 0) for r in before)
    _move_occluder(world, _line_of_sight_to_tip(world))
    hidden = [engine.step() for _ in range(10)]  # 0.67 s < the 1 s timeout
    tip = engine.parts.roles["tip"][0]
    assert all(not r.points_valid[tip] for r in hidden[1:])
    assert all(np.all(r.dtheta == 0) for r in hidden[1:]), (
        "the arm must hold while tracking is lost"
    )
    assert all(np.isnan(r.points[tip]).all() for r in hidden[1:])  # never a guessed position
    lost = [e for r in hidden for e in r.events if e.kind == "tracking"]
    assert lost and "tip" in lost[0].message and lost[0].level == "warning"
    assert engine.state is EngineState.RUNNING
    for r in hidden:  # no Broyden update from a bad frame
        np.testing.assert_array_equal(r.jacobian, before[-1].jacobian)
    _move_occluder(world, OUT_OF_VIEW)
    back = [engine.step() for _ in range(15)]
    assert any(e.kind == "tracking" and "back" in e.message for r in back for e in r.events)
    assert any(np.any(r.dtheta != 0) for r in back), "control resumes when tracking returns"
    # the first valid frame re-bases the update instead of learning the gap as one jump
    assert not back[0].jacobian_updated


def test_loss_longer_than_the_timeout_is_a_fault(occluded):
    engine = occluded
    world = engine.parts.world
    _start(engine)
    for _ in range(10):
        engine.step()
    _move_occluder(world, _line_of_sight_to_tip(world))
    recs = [engine.step() for _ in range(25)]  # 1.67 s of lockstep time
    assert engine.state is EngineState.FAULT
    assert "tracking lost" in engine.fault_reason and "tip" in engine.fault_reason
    assert all(np.all(r.dtheta == 0) for r in recs[1:])
