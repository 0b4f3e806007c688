"""The CRTK link drops and comes back, in real time: MuJoCo arm behind the simulated PSM node
on a real (in-process) ROS master, the engine's :class:`CrtkArm` talking to it through a
rosbridge server that the test stops and restarts.

While the link is down the bridge's feedback goes stale: the engine holds within one
control period, says why, learns nothing; when rosbridge is back it resumes (or, after
``feedback_fault_s``, it is a FAULT that needs Enable).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine import commands as c
from app.backend.engine.parts import SessionParts
from app.backend.engine.telemetry import EngineState
from app.backend.session.presets import method_config
from app.backend.session.sources import TruthSource

pytestmark = pytest.mark.ros


class Collector:
    """An engine sink keeping every record (thread-safe snapshot)."""

    def __init__(self) -> None:
        self.records: list = []
        self.lock = threading.Lock()

    def write(self, rec) -> None:
        with self.lock:
            self.records.append(rec)

    def since(self, i: int) -> list:
        with self.lock:
            return self.records[i:]

    def __len__(self) -> int:
        with self.lock:
            return len(self.records)


def wait(pred, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


@pytest.fixture
def linked():
    """``(engine, collector, restart)``: engine on CrtkArm -> rosbridge -> PSM node -> MuJoCo."""
    try:
        from app.backend.crtk._rospy import ensure_node
        from app.backend.crtk.simulated.master import free_port, process_master
    except ImportError as exc:  # pragma: no cover - ROS missing
        pytest.skip(f"ROS 1 not installed ({exc})")
    try:
        master = process_master()
        ensure_node("pytest", master.uri)
    except Exception as exc:  # noqa: BLE001 - Debian's ROS packages missing
        pytest.skip(f"ROS 1 not available: {exc}")
    from app.backend.crtk.config import CrtkConfig
    from app.backend.crtk.crtk_arm import CrtkArm
    from app.backend.crtk.simulated.psm_node import PsmNode, PsmNodeConfig
    from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer
    from sim import SimWorld

    ns = f"rel{time.monotonic_ns() % 10**9}/PSM1"
    world = SimWorld("free", robot="endowrist5", seed=0, render=False, realtime=True)
    target = world.sample_target(np.random.default_rng(3))
    node = PsmNode(world.arm, PsmNodeConfig(arm=ns))
    port = free_port()
    servers = [RosbridgeServer(port=port).start()]
    arm = CrtkArm(CrtkConfig(arm=ns, transport="rosbridge", rosbridge_url=servers[0].url))
    parts = SessionParts(
        robot="endowrist5",
        scene="free",
        seed=0,
        arm=arm,
        source=TruthSource(world, np.random.default_rng(7)),
        marker_names=tuple(m.name for m in world.markers),
        roles={r: tuple(world.feature_indices(r)) for r in ("tip", "curvature")},
        resolution=tuple(world.resolution),
        arm_kind="crtk",
        world=world,
        lockstep=False,
        extra_close=(node.close,),
    )

    def restart() -> None:
        servers.append(RosbridgeServer(port=port).start())

    made: list[SessionEngine] = []

    def make(config: EngineConfig) -> tuple[SessionEngine, Collector]:
        engine = SessionEngine(parts, method_config("paper", "endowrist5", 3), config)
        sink = Collector()
        engine.add_sink(sink)
        engine.start_loop()
        made.append(engine)
        return engine, sink

    yield make, servers, restart, target
    for e in made:
        e.close()
    for s in servers:
        try:
            s.close()
        except RuntimeError:  # already closed by the test
            pass


def _run_until_moving(engine, sink, target) -> None:
    for cmd in (
        c.Enable(home=True, source="t"),
        c.SetTarget(u=target[0], v=target[1], source="t"),
        c.Start(source="t"),
    ):
        res = engine.submit_wait(cmd, timeout_s=30.0)
        assert res.ok, res.message
    moving = wait(lambda: any(np.any(r.dtheta != 0) for r in sink.since(0)), 20.0)
    assert moving, [(r.controller_status, [e.message for e in r.events]) for r in sink.since(0)]


def test_a_dropped_link_holds_reports_and_resumes_on_reconnect(linked):
    make, servers, restart, target = linked
    engine, sink = make(EngineConfig(feedback_fault_s=60.0))
    _run_until_moving(engine, sink, target)
    servers[0].close()  # the rosbridge server (or the network) goes away
    mark = len(sink)
    assert wait(lambda: any(r.controller_status == "stale_feedback" for r in sink.since(mark)), 5.0)
    down = sink.since(mark)
    first = next(i for i, r in enumerate(down) if r.controller_status == "stale_feedback")
    stale = [r for r in down[first:] if r.controller_status == "stale_feedback"]
    assert all(np.all(r.dtheta == 0) and not r.jacobian_updated for r in stale)
    assert any("ms old" in e.message and e.level == "warning" for r in down for e in r.events)
    assert engine.state is EngineState.RUNNING
    restart()
    mark = len(sink)
    assert wait(
        lambda: any("fresh again" in e.message for r in sink.since(mark) for e in r.events), 30.0
    ), "roslibpy reconnects and the engine sees fresh feedback"
    after = len(sink)
    assert wait(lambda: any(np.any(r.dtheta != 0) for r in sink.since(after)), 20.0)
    assert engine.state in (EngineState.RUNNING, EngineState.CONVERGED)


def test_a_link_down_for_longer_than_the_limit_is_a_fault(linked):
    make, servers, _, target = linked
    engine, sink = make(EngineConfig(feedback_fault_s=1.0))
    _run_until_moving(engine, sink, target)
    servers[0].close()
    assert wait(lambda: engine.state is EngineState.FAULT, 10.0)
    assert "stale" in engine.fault_reason
    mark = len(sink)
    assert wait(lambda: len(sink) > mark + 5, 5.0)
    assert all(np.all(r.dtheta == 0) for r in sink.since(mark))
