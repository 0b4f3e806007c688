"""Goals other than a tip target or a radius, on the real simulator (ground-truth features,
``--no-render``): S-shape and mixed goals, EM and FBG feedback, a followed circle; the
commands' checks; ``ddpmi run``."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.cli.run import main as run_main
from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState
from app.backend.goals.goal import KPX
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.goal_options import option_goal_command
from app.backend.session.headless import RunConfig, run_session
from app.backend.session.presets import method_config

from .conftest import ready


def _run(**kw):
    cfg = RunConfig(render=False, max_steps=kw.pop("max_steps", 900), **kw)
    return run_session(cfg, keep_records=True)


def test_s_shape_goal_converges_on_cm3():
    res, recs = _run(robot="cm3", shape="s", radii="random", seed=1, method="paper")
    assert res["converged"], res
    assert res["goal_kind"] == "s_shape" and res["ede_unit"] == "1/kpx"
    assert res["eps_px"] == 0.5 and res["final_ede_px"] <= 0.5
    last = recs[-1]
    assert np.linalg.norm(last.gamma - last.gamma_d) <= 0.5
    assert np.all(np.sign(last.gamma) == np.sign(last.gamma_d))  # a C stays a C
    # the goal was away from the start shape: the robot had to change it
    assert np.linalg.norm(recs[0].gamma - recs[0].gamma_d) > 2.0


def test_mixed_goal_reaches_tip_and_bend_on_cm3():
    res, recs = _run(robot="cm3", shape="mixed", target="random", seed=1, method="ddpmi")
    assert res["converged"], res
    assert res["goal_kind"] == "mixed" and res["ede_unit"] == "px"
    last = recs[-1]
    u, v, kappa = last.gamma_d
    tip = last.true_points[4]
    assert np.linalg.norm(tip - [u, v]) < 2.0
    assert abs(last.gamma[2] - kappa) < 0.5  # 1/kpx (weight 2: 1 px of EDE per 0.5 /kpx)
    assert np.linalg.norm(recs[0].gamma[:2] - recs[0].gamma_d[:2]) > 10.0


def _sensor_engine(robot: str, feedback: str, seed: int, method: str = "paper"):
    parts = sim_factory(SimOptions(render=False, feedback=feedback))(robot, "free", seed)
    return SessionEngine(parts, method_config(method, robot, 3), EngineConfig(method=method))


@pytest.mark.parametrize("feedback", ["em", "fbg"])
@pytest.mark.parametrize(
    ("robot", "seed", "method"), [("cm3", 1, "ddpmi"), ("endowrist5", 0, "paper")]
)
def test_sensor_feedback_converges_in_mm(robot, seed, method, feedback):
    """The same controller on 3-D points in the sensor's unknown frame: the sampled target is
    reached in truth (the sensor's noise-free reading), not only in the filtered estimate."""
    engine = _sensor_engine(robot, feedback, seed, method)
    try:
        goal = option_goal_command(
            RunConfig(robot=robot, feedback=feedback, target="random", seed=seed), engine
        )
        for cmd in (c.Enable(home=True, source="cli"), goal, c.Start(source="cli")):
            assert engine.submit_wait(cmd).ok
        sensor, target = engine.parts.source.sensor, engine.goal.gamma_d_array
        start_error = np.linalg.norm(sensor.true_positions()[-1] - target)
        for _ in range(900):
            rec = engine.step()
            if rec.state is EngineState.CONVERGED:
                break
        assert rec.state is EngineState.CONVERGED, rec.ede
        assert rec.points.shape[1] == 3 and rec.goal_kind == "position3d" and rec.ede <= 0.25
        assert start_error > 3.0  # mm
        assert np.linalg.norm(sensor.true_positions()[-1] - target) < 0.5  # mm, in truth
    finally:
        engine.close()


def test_a_circle_is_followed_with_bounded_error():
    """One 10 px circle in 15 s around an interior tip point (EndoWrist, dynamic Broyden)."""
    res, recs = _run(robot="endowrist5", path="circle", seed=1, method="ddpmi", max_steps=700)
    path = res["path"]
    assert path["phase"] == "done" and res["converged"], res
    track = path["tracking"]
    assert track["n"] == pytest.approx(15 * 15, abs=2)  # every following step, true tip
    assert track["rms"] < 2.0 and track["max"] < 5.0, track  # px; measured 0.4 / 1.3
    following = [r for r in recs if r.controller_status == "ok"]
    assert len({tuple(r.gamma_d) for r in following}) > 150  # the goal moved every step
    assert all(r.state is EngineState.RUNNING for r in following)  # never "converged" on the way


def test_goal_commands_check_the_session(engine_factory):
    cam = engine_factory("endowrist5", "free")
    ready(cam)
    cases = [
        (c.SetSensorTarget(x=1.0, y=2.0, z=3.0, source="test"), "3-D sensor feedback"),
        (
            c.SetShape(radii=(100.0, -100.0), source="test"),
            "no 's_shape' points",
        ),  # the EndoWrist has 4 bands
        (c.SetShape(radii=(2.0, 100.0), source="test"), "R1"),
        (c.SetMixed(u=100.0, v=100.0, radius_px=1.0, source="test"), "radius_px"),
        (
            c.SetMixed(u=100.0, v=100.0, radius_px=300.0, curvature_weight=0.0, source="test"),
            "curvature_weight",
        ),
        (c.SetPath(points=((0.0, 10.0, 10.0), (1.0, 400.0, 10.0)), source="test"), "outside"),
        (
            c.SetPath(points=((0.0, 10.0, 10.0), (0.0, 20.0, 10.0)), source="test"),
            "increase strictly",
        ),
        (
            c.SetPath(points=((0.0, 1.0, 2.0, 3.0), (1.0, 1.0, 2.0, 3.0)), source="test"),
            "(t_s, u, v) px",
        ),
    ]
    for cmd, message in cases:
        res = cam.submit_wait(cmd)
        assert not res.ok and res.code == "invalid" and message in res.message, (cmd, res)
    assert cam.goal is None
    # ε follows the goal's unit and comes back for a pixel goal
    cm3 = engine_factory("cm3", "free")
    ready(cm3)
    assert cm3.submit_wait(c.SetShape(radii=(300.0, float("inf")), source="test")).ok
    assert cm3.controller_config.eps == 0.5 and cm3.goal.gamma_d == (KPX / 300.0, 0.0)
    assert cm3.submit_wait(c.SetTarget(u=150.0, v=120.0, source="test")).ok
    assert cm3.controller_config.eps == 1.0


def test_sensor_session_refuses_pixel_goals():
    engine = _sensor_engine("cm3", "fbg", 0)
    parts = engine.parts
    try:
        ready(engine)
        res = engine.submit_wait(c.SetTarget(u=100.0, v=100.0, source="test"))
        assert not res.ok and "3-D sensor" in res.message
        res = engine.submit_wait(c.SetSensorTarget(x=3000.0, y=0.0, z=0.0, source="test"))
        assert not res.ok and "range" in res.message
        tip = parts.source.sensor.true_positions()[-1]
        assert engine.submit_wait(
            c.SetSensorTarget(x=tip[0], y=tip[1] + 2, z=tip[2], source="test")
        ).ok
        assert engine.submit_wait(c.Start(source="test")).ok
        rec = engine.step()
        assert rec.points.shape == (8, 3) and rec.goal_kind == "position3d"
        snap = engine.snapshot().as_json()
        assert (snap["feedback"], snap["point_dim"], snap["point_unit"]) == ("fbg", 3, "mm")
        assert snap["goal"]["unit"] == "mm" and snap["goal"]["eps"] == 0.25
    finally:
        engine.close()


def test_snapshot_has_the_fitted_arcs_and_the_path(engine_factory):
    engine = engine_factory("cm3", "free")
    ready(engine)
    assert engine.submit_wait(c.SetShape(radii=(300.0, 300.0), source="test")).ok
    assert engine.submit_wait(c.Start(source="test")).ok
    engine.step()
    arcs = engine.snapshot().as_json()["shape_fit"]
    assert len(arcs) == 2 and all(len(a["points"]) == 24 for a in arcs)
    assert all(a["signed_radius_px"] > 0 for a in arcs)  # the home pose is a C
    rows = ((0.0, 150.0, 120.0), (2.0, 160.0, 120.0))
    assert engine.submit_wait(c.SetPath(points=rows, source="test")).ok
    snap = engine.snapshot().as_json()
    assert snap["path"]["phase"] == "approach" and snap["path"]["points"] == [list(r) for r in rows]
    assert snap["goal"]["kind"] == "target" and snap["goal"]["gamma_d"] == [150.0, 120.0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--shape", "s"], "--radii"),
        (["--radii", "100,100"], "--shape s"),
        (["--shape", "s", "--radii", "100"], "R1,R2"),
        (["--shape", "mixed", "--target", "10,10"], "--radius"),
        (["--feedback", "em", "--radius", "300"], "3-D point goal"),
        (["--feedback", "em", "--target", "1,2"], "X,Y,Z"),
        (["--feedback", "fbg", "--target", "random", "--method", "yip2014"], "image points"),
        (["--path", "no_such_path.csv"], "no_such_path.csv"),
        (["--path", "circle", "--target", "1,2"], "goal of its own"),
        (["--target", "random", "--radius", "300"], "mixed"),  # random tip with a fixed bend
    ],
)
def test_bad_goal_options_exit_2_with_a_message(args, message, capsys):
    assert run_main([*args, "--robot", "cm3", "--no-render", "--json"]) == 2
    out = capsys.readouterr()
    assert message in out.err and out.out == ""
