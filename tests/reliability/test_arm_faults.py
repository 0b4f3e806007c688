"""Arm faults on the simulated arm: FAULT in mid-run, a dead link.

(Stale feedback and the CRTK bridge disconnecting and reconnecting, in real time through
rosbridge: test_crtk_link.py. In lockstep the engine advances the arm itself, so its
feedback is never late.)
"""

from __future__ import annotations

import numpy as np

from app.backend.engine import commands as c
from app.backend.engine.telemetry import EngineState

from .conftest import SRC, converged, held, ok, run, start


def test_an_arm_fault_mid_run_holds_says_why_and_needs_enable(make):
    engine = make("endowrist5", "free", seed=1)
    start(engine)
    run(engine, 15)
    sim_arm = engine.parts.arm.inner
    sim_arm._fault("PID tracking error (injected)")  # what the dVRK's PID does on its own
    recs = run(engine, 10)
    assert engine.state is EngineState.FAULT and "tracking error (injected)" in engine.fault_reason
    assert held(recs) and np.ptp([r.theta_cmd for r in recs], axis=0).max() == 0.0
    assert not engine.submit_wait(c.Start(source=SRC)).ok  # no restart without enable
    ok(engine, c.Enable(home=True, source=SRC))
    ok(engine, c.Start(source=SRC))
    assert run(engine, 900, converged)[-1].state is EngineState.CONVERGED


def test_a_dead_link_on_servo_faults_at_once(make):
    engine = make("endowrist5", "free", seed=3)
    start(engine)
    run(engine, 10)
    engine.parts.arm.servo_error = "rosbridge connection closed"
    recs = run(engine, 5)
    assert engine.state is EngineState.FAULT
    assert "servo_jp failed" in engine.fault_reason and "connection closed" in engine.fault_reason
    assert held(recs) and np.all(recs[0].theta_cmd == recs[0].theta_ref)
