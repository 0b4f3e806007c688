"""Property: over 10,000 random sessions and command sequences no joint limit is exceeded
and no step is larger than Δθmax (plus, for an input with declared play that the controller
takes up, that play: it moves nothing).

One simulated world per robot is built once and reset to a new seed per case
(``world.reset(seed)``: camera perturbation and noise redrawn, home pose, arm DISABLED); a
fresh engine runs on it with ground-truth features (the scene's pixel noise), so a case
costs a few milliseconds (homing, from the home pose, takes 10 ms of simulated time
instead of the arm's 0.2 s minimum move). Each case enables, sets a goal and starts, then applies up to
three random commands (valid or not: targets outside the image, huge jogs, NaN, step bounds
changed mid-run, E-stop, pause, teleop ...) with a few control steps after each.
``DDPMI_PROPERTY_CASES`` changes the number of cases (10,000 for a thorough run).
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.session.factory import SimOptions, sim_parts
from app.backend.session.presets import method_config
from app.backend.session.sources import TruthSource
from sim.arm import SimArmConfig

CASES = int(os.environ.get("DDPMI_PROPERTY_CASES", "10000"))
ROBOTS = ("endowrist5", "cm3")
S = "prop"

finite = st.floats(-3.0, 3.0, allow_nan=False)
anything = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.floats(-1e6, 1e6))
pixel = st.floats(-40.0, 360.0, allow_nan=False)


@functools.cache
def _commands(n: int) -> st.SearchStrategy:
    bound = st.floats(1e-5, 0.2, allow_nan=False)
    return st.one_of(
        st.builds(c.SetTarget, u=pixel, v=pixel, source=st.just(S)),
        st.builds(c.SetCurvature, radius_px=st.floats(-100, 3000), source=st.just(S)),
        st.builds(c.Jog, joint=st.integers(-1, n), delta=anything, source=st.just(S)),
        st.builds(c.SetMode, mode=st.sampled_from(["teleop", "autonomy", "x"]), source=st.just(S)),
        st.builds(
            c.SetParams,
            step_max=st.one_of(st.none(), st.tuples(*[bound] * n)),
            beta=st.one_of(st.none(), st.floats(-0.5, 1.5)),
            j0_mode=st.one_of(st.none(), st.sampled_from(["ones", "identity", "probe"])),
            source=st.just(S),
        ),
        st.builds(
            c.SetNoGo,
            rects=st.lists(st.tuples(pixel, pixel, pixel, pixel), max_size=2).map(tuple),
            source=st.just(S),
        ),
        st.sampled_from(
            [
                c.Start(source=S),
                c.Pause(source=S),
                c.Resume(source=S),
                c.Stop(source=S),
                c.EStop(source=S),
                c.Enable(home=True, source=S),
                c.Disable(source=S),
                c.Home(source=S),
            ]
        ),
    )


@pytest.fixture(scope="module")
def worlds():
    """Per robot: the parts on one world, and reachable start targets (sampling one costs
    ~0.2 s of rollouts, far more than a case)."""
    built = {}
    for r in ROBOTS:
        parts = sim_parts(r, "free", 0, SimOptions(render=False))
        # homing from the home pose is a move of min_move_s (0.2 s by default): the same
        # move, 10 ms long, keeps a case cheap
        parts.world.arm.config = SimArmConfig(min_move_s=0.01)
        parts.arm = parts.world.arm
        rng = np.random.default_rng(1)
        built[r] = (parts, [parts.world.sample_target(rng) for _ in range(8)])
    yield built
    for parts, _ in built.values():
        parts.close()


def _engine(parts, seed: int, method: str) -> SessionEngine:
    world = parts.world
    world.reset(seed)
    parts.seed = seed
    parts.source = TruthSource(world, np.random.default_rng([seed, 7]))
    cfg = method_config(method, parts.robot, len(parts.arm.joint_names))
    return SessionEngine(parts, cfg, EngineConfig(method=method, unreachable_window_s=0.5))


def _check(engine: SessionEngine, steps: int) -> None:
    arm = engine.parts.arm
    lo, hi = arm.joint_limits.lower, arm.joint_limits.upper
    for _ in range(steps):
        rec = engine.step()
        bound = engine.controller_config.step_max  # the bound in force for this step
        cmd, ref = rec.theta_cmd, rec.theta_ref
        assert np.isfinite(cmd).all() and np.isfinite(rec.dtheta).all()
        assert np.all(cmd >= lo) and np.all(cmd <= hi), f"command {cmd} outside [{lo}, {hi}]"
        assert np.all(rec.theta >= lo - 1e-12) and np.all(rec.theta <= hi + 1e-12)
        step = np.abs(cmd - ref)
        # an input with declared play may cross it on top of its box: the play moves nothing
        cfg = engine.controller_config
        play = cfg.backlash if cfg.backlash and cfg.backlash_takeup > 0 else 0.0
        limit = np.asarray(bound) + np.asarray(play)
        assert np.all(step <= limit + 1e-12), f"step {step} > Δθmax {bound} + play {play}"


def test_no_joint_limit_or_step_bound_is_exceeded(worlds, record_property):
    ran = []

    @settings(
        max_examples=CASES,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(
        data=st.data(),
        robot=st.sampled_from(ROBOTS),
        seed=st.integers(0, 2**31 - 1),
        method=st.sampled_from(["paper", "ddpmi"]),
    )
    def case(data, robot, seed, method):
        parts, targets = worlds[robot]
        engine = _engine(parts, seed, method)
        n = len(parts.arm.joint_names)
        u, v = targets[seed % len(targets)]
        for cmd in (
            c.Enable(home=True, source=S),
            c.SetTarget(u=u, v=v, source=S),
            c.Start(source=S),
        ):
            assert engine.submit_wait(cmd).ok
        _check(engine, data.draw(st.integers(1, 2), "first steps"))
        for cmd in data.draw(st.lists(_commands(n), max_size=3), "commands"):
            engine.submit_wait(cmd)  # refused or applied: the bounds must hold either way
            _check(engine, data.draw(st.integers(0, 2), "steps"))
        ran.append(1)

    case()
    print(f"\nlimits property: {len(ran)} random sessions, no limit or step bound exceeded")
    record_property("property_cases", len(ran))
    assert len(ran) >= CASES
