"""schemathesis against the served OpenAPI schema: no request, valid or not, gets a 5xx, and
the session is consistent afterwards (the loop runs, the state is valid, a session still
runs end to end and E-stop still stops it).

The server is the real one (uvicorn on a free port) over an engine whose loop thread runs
the simulator; every operation gets ``DDPMI_FUZZ_EXAMPLES`` schema-valid and as many
schema-violating requests (default 12 + 12).
"""

from __future__ import annotations

import os
import time

import httpx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable

from app.backend.api.server import ApiServer, create_app
from app.backend.engine import EngineConfig, SessionEngine
from app.backend.engine.telemetry import EngineState
from app.backend.session.factory import SimOptions, sim_factory
from app.backend.session.presets import method_config

schemathesis = pytest.importorskip("schemathesis")
from schemathesis import GenerationMode  # noqa: E402

EXAMPLES = int(os.environ.get("DDPMI_FUZZ_EXAMPLES", "12"))


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    rec = tmp_path_factory.mktemp("recordings")
    (rec / "20260101T000000Z-run").mkdir()
    factory = sim_factory(SimOptions(render=False))
    parts = factory("endowrist5", "free", 0)
    engine = SessionEngine(
        parts,
        method_config("paper", "endowrist5", 3),
        EngineConfig(method="paper"),
        factory=factory,
    )
    engine.start_loop()
    server = ApiServer(create_app(engine, recordings_dir=rec), port=0).start()
    yield engine, server
    server.stop()
    engine.close()


def test_no_request_gets_a_5xx_and_the_session_stays_consistent(served, record_property):
    engine, server = served
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    calls: list[tuple[str, int]] = []
    failures: list[str] = []
    for result in schema.get_all_operations():
        op = result.ok()
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            _fuzz(op, mode, server.url, calls, failures)
    print(f"\nschemathesis: {len(calls)} requests over the served schema, {len(failures)} 5xx")
    record_property("fuzzed_requests", len(calls))
    assert not failures, failures[:5]
    assert len({label for label, _ in calls}) >= 20  # every route was exercised
    _assert_consistent(engine, server)


def _fuzz(op, mode, url: str, calls: list, failures: list) -> None:
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=op.as_strategy(generation_mode=mode))
    def check(case):
        if len(calls) % 2 == 0:  # half the requests from one steady client
            case.headers = {**(case.headers or {}), "X-DDPMI-Client": "fuzz"}
        resp = case.call(base_url=url, timeout=30)
        calls.append((op.label, resp.status_code))
        if resp.status_code >= 500:
            failures.append(f"{op.label} -> {resp.status_code}: {resp.text[:200]}")

    try:
        check()
    except Unsatisfiable:  # nothing to violate (a route without parameters or body)
        assert mode is GenerationMode.NEGATIVE


def _assert_consistent(engine: SessionEngine, server: ApiServer) -> None:
    assert engine.loop_alive, "the control loop died"
    with httpx.Client(base_url=server.url, timeout=30, headers={"X-DDPMI-Client": "check"}) as cl:
        st = cl.get("/api/state").json()
        assert st["state"] in {s.value for s in EngineState}
        step, deadline = st["step"], time.monotonic() + 30
        while cl.get("/api/state").json()["step"] <= step:
            assert time.monotonic() < deadline, "the loop no longer steps"
            time.sleep(0.05)
        assert cl.post("/api/control", json={"force": True}).status_code == 200
        assert cl.post("/api/stop").status_code in (200, 409)
        if (
            cl.post("/api/session", json={"robot": "endowrist5", "scene": "free"}).status_code
            != 200
        ):
            pytest.fail("the session cannot be rebuilt after the fuzzing")
        assert cl.post("/api/enable").status_code == 200
        u, v = engine.parts.world.sample_target(np.random.default_rng(2))
        assert cl.post("/api/target", json={"u": u, "v": v}).status_code == 200
        assert cl.post("/api/start").status_code == 200
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            st = cl.get("/api/state").json()
            if st["dtheta"] and any(d != 0 for d in st["dtheta"]):
                break
            time.sleep(0.05)
        assert any(d != 0 for d in st["dtheta"]), "a fresh session no longer moves"
        assert cl.post("/api/estop").status_code == 200
        step, deadline = cl.get("/api/state").json()["step"], time.monotonic() + 30
        while (st := cl.get("/api/state").json())["step"] <= step + 1:  # a step after it
            assert time.monotonic() < deadline, "the loop no longer steps"
            time.sleep(0.05)
        assert st["state"] == "FAULT" and st["estop"] and all(d == 0 for d in st["dtheta"])
