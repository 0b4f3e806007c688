"""The FastAPI service end to end: httpx against uvicorn on a free port, engine loop running."""

from __future__ import annotations

import json
import time

import httpx
import pytest
import websockets.sync.client

from app.backend.api.server import ApiServer, create_app

from .conftest import build_engine


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    rec_dir = tmp_path_factory.mktemp("recordings")
    (rec_dir / "20260101T000000Z-cm3-free").mkdir()
    (rec_dir / "20260101T000000Z-cm3-free" / "manifest.json").write_text(
        json.dumps({"robot": "cm3"})
    )
    engine = build_engine("endowrist5", "free", method="paper")
    engine.start_loop()  # lockstep engine paced at 15 Hz by its own thread
    server = ApiServer(create_app(engine, recordings_dir=rec_dir), host="127.0.0.1", port=0).start()
    with httpx.Client(base_url=server.url, timeout=10) as client:
        yield engine, server, client
    server.stop()
    engine.close()


def _wait(client, pred, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = client.get("/api/state").json()
        if pred(st):
            return st
        time.sleep(0.05)
    raise AssertionError(f"condition not met; last state {st['state']} step {st['step']}")


def test_openapi_schema_is_served(served):
    _, _, client = served
    schema = client.get("/openapi.json").json()
    for path in (
        "/api/state",
        "/api/target",
        "/api/curvature",
        "/api/start",
        "/api/estop",
        "/api/jog",
        "/api/params",
        "/api/recordings",
        "/api/session",
        "/api/points",
    ):
        assert path in schema["paths"], path


def test_openapi_declares_errors_enums_and_typed_state(served):
    """What a client generator needs: the error answers each route gives, the choices of
    enum-like fields, and the shape of the state and the parameters."""
    _, _, client = served
    schema = client.get("/openapi.json").json()
    paths, comps = schema["paths"], schema["components"]["schemas"]
    for path in ("/api/target", "/api/start", "/api/mode", "/api/jog"):
        assert {"401", "403", "409", "422", "504"} <= set(paths[path]["post"]["responses"]), path
    assert {"401", "403", "409", "422", "504"} <= set(paths["/api/params"]["put"]["responses"])
    assert {"401", "403", "400", "404"} <= set(paths["/api/recordings/{name}"]["get"]["responses"])

    def enum_of(model: str, field: str) -> set[str]:
        prop = comps[model]["properties"][field]
        options = prop.get("anyOf", [prop])
        return {v for o in options for v in o.get("enum", [])}

    assert enum_of("ModeBody", "mode") == {"teleop", "autonomy"}
    assert enum_of("ParamsBody", "j0_mode") == {"ones", "scaled", "identity", "matrix", "probe"}
    assert enum_of("ParamsBody", "qp_backend") == {"daqp", "piqp"}
    ok = paths["/api/state"]["get"]["responses"]["200"]["content"]["application/json"]
    assert ok["schema"]["$ref"].endswith("/StateModel")
    assert {"state", "phase", "jacobian", "ede", "events"} <= set(comps["StateModel"]["properties"])
    params = paths["/api/params"]["get"]["responses"]["200"]["content"]["application/json"]
    assert params["schema"]["$ref"].endswith("/ParamsModel")
    # the typed models hold what the engine really answers
    st = client.get("/api/state").json()
    assert st["state"] in comps["EngineState"]["enum"] and isinstance(st["seed"], int)
    assert set(client.get("/api/params").json()) == set(comps["ParamsModel"]["properties"])
    bad = client.post("/api/mode", json={"mode": "warp"})
    assert bad.status_code == 422 and "teleop" in bad.text


def test_session_runs_through_the_api(served):
    engine, _, client = served
    assert client.post("/api/enable").status_code == 200
    st = _wait(client, lambda s: s["state"] == "HOMED")
    assert st["joint_names"] == ["wrist_pitch", "wrist_yaw", "roll"]
    r = client.post("/api/target", json={"u": 150.0, "v": 100.0})
    assert r.status_code == 200, r.text
    assert client.post("/api/start").status_code == 200
    st = _wait(client, lambda s: s["state"] == "RUNNING" and s["step"] > 5)
    assert st["target"] == [150.0, 100.0] and st["jacobian"] is not None and len(st["theta"]) == 3
    r = client.put("/api/params", json={"beta": 0.6})
    assert r.status_code == 200 and r.json()["beta"] == 0.6
    assert client.get("/api/params").json()["beta"] == 0.6
    assert client.post("/api/estop").status_code == 200
    st = _wait(client, lambda s: s["estop"])
    assert st["state"] == "FAULT"
    st2 = _wait(client, lambda s, step=st["step"]: s["step"] > step + 1)  # the loop goes on
    assert all(d == 0 for d in st2["dtheta"])  # commanding nothing
    assert client.post("/api/start").status_code == 409  # E-stop needs an explicit enable
    assert client.post("/api/enable").status_code == 200


@pytest.mark.parametrize(
    "path,body",
    [
        ("/api/target", {"u": 500, "v": 10}),
        ("/api/target", {"u": "NaN", "v": 10}),
        ("/api/target", {"u": 10}),
        ("/api/target", {"u": 10, "v": 10, "x": 1}),
        ("/api/target", [[10, 10], [10, 1e9]]),
        ("/api/curvature", {}),
        ("/api/curvature", {"radius_px": -5}),
        ("/api/jog", {"joint": 9, "delta": 0.1}),
        ("/api/jog", {"joint": 0, "delta": "lots"}),
    ],
)
def test_bad_input_gets_422_and_changes_nothing(served, path, body):
    _, _, client = served
    before = client.get("/api/state").json()
    r = client.post(path, content=json.dumps(body), headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"]
    after = client.get("/api/state").json()
    assert (after["goal"], after["waypoints"]) == (before["goal"], before["waypoints"])


def test_bad_params_get_422(served):
    _, _, client = served
    before = client.get("/api/params").json()
    assert client.put("/api/params", json={"beta": 3}).status_code == 422
    assert client.put("/api/params", json={"step_max": [0.1]}).status_code == 422
    assert client.put("/api/params", json={"qp_backend": "cplex"}).status_code == 422
    assert client.get("/api/params").json() == before


def test_another_client_is_read_only(served):
    _, _, client = served
    r = client.post("/api/target", json={"u": 20, "v": 20}, headers={"X-DDPMI-Client": "intruder"})
    assert r.status_code == 403 and "read-only" in r.json()["detail"]


def test_recordings_list_and_traversal(served):
    _, _, client = served
    names = [r["name"] for r in client.get("/api/recordings").json()]
    assert names == ["20260101T000000Z-cm3-free"]
    assert client.get("/api/recordings/20260101T000000Z-cm3-free").json()["manifest"] == {
        "robot": "cm3"
    }
    assert client.get("/api/recordings/..%2F..%2Fetc").status_code in (400, 404)
    assert client.get("/api/recordings/.hidden").status_code == 400
    assert client.get("/api/recordings/nope").status_code == 404


def test_stream_delivers_the_state(served):
    _, server, _ = served
    url = server.url.replace("http", "ws") + "/api/stream?hz=20"
    with websockets.sync.client.connect(url) as ws:
        msgs = [json.loads(ws.recv(timeout=5)) for _ in range(15)]
    steps = [m["step"] for m in msgs]
    assert steps == sorted(steps) and steps[-1] > steps[0]  # live, not a replayed snapshot
    assert {"state", "phase", "ede", "ymm", "jacobian", "theta", "events"} <= set(msgs[-1])


def test_shape_mixed_sensor_and_path_goals(served):
    engine, _, client = served
    assert client.post("/api/enable").status_code == 200
    r = client.post("/api/mixed", json={"u": 150.0, "v": 100.0, "radius_px": 300.0})
    assert r.status_code == 200, r.text
    assert client.get("/api/state").json()["goal"]["kind"] == "mixed"
    path = [[0.0, 150.0, 100.0], [1.0, 155.0, 100.0], [2.0, 160.0, 104.0]]
    r = client.post("/api/path", json={"points": path})
    assert r.status_code == 200, r.text
    assert client.post("/api/path", json={"points": [[1.0, 5, 5], [0.5, 6, 6]]}).status_code == 422
    assert client.post("/api/shape", json={"radii": [300, "x"]}).status_code == 422
    r = client.post("/api/sensor_target", json={"x": 1.0, "y": 2.0, "z": 3.0})
    assert r.status_code == 422 and "sensor" in r.json()["detail"]  # a camera session


def test_points_are_refused_by_a_session_without_lk(served):
    _, _, client = served
    r = client.post("/api/points", json={"points": [[10.0, 10.0]]})
    assert r.status_code == 422 and "--tracker lk" in r.text
    assert client.post("/api/points", json={"points": []}).status_code == 422
