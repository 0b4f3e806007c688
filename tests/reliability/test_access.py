"""No drive-by commands: the console's API and GUI answer only requests that carry its token,
come from its own pages (Origin) and name this machine (Host). A refused request changes
nothing: engine state, goal, control and the arm's position are compared before and after.

A real console (real-time MuJoCo arm, uvicorn API, viser GUI) on loopback ports; requests
with httpx and a websockets client, as a browser or another program would send them.
"""

from __future__ import annotations

import re

import httpx
import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.backend.access import AccessPolicy

EVIL = "http://evil.example"


@pytest.fixture(scope="module")
def console():
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    app = ConsoleApp(ConsoleConfig(method="paper", port=0, api_port=0, record=False))
    app.start()
    yield app
    app.stop()


def _auth(app) -> dict[str, str]:
    return {"Authorization": f"token {app.urls.token}"}


def _snapshot(app) -> tuple:
    e = app.engine
    arm = e.parts.arm
    return (
        e.state,
        e.goal,
        e.arbiter.holder,
        e.estopped,
        tuple(arm.setpoint_js().position),
        tuple(np.round(arm.measured_js().position, 9)),
    )


@pytest.mark.parametrize(
    ("path", "headers", "token", "status"),
    [
        ("/api/enable", {}, False, 401),  # no token
        ("/api/enable", {"Authorization": "token wrong"}, False, 401),
        ("/api/control", {"X-DDPMI-Token": "wrong"}, False, 401),
        # a page elsewhere: a "simple" cross-site POST needs no preflight; SameSite=Strict
        # keeps the cookie off it, and even with the token the Origin refuses it
        ("/api/enable", {"Origin": EVIL, "Content-Type": "text/plain"}, False, 403),
        ("/api/enable", {"Origin": EVIL, "Content-Type": "text/plain"}, True, 403),
        ("/api/estop", {"Origin": EVIL}, True, 403),
        ("/api/start", {"Origin": "null"}, True, 403),
        ("/api/enable", {"Sec-Fetch-Site": "cross-site"}, True, 403),
        ("/api/enable", {"Host": "evil.example:8000"}, True, 403),  # DNS rebinding
    ],
)
def test_a_refused_request_changes_nothing(console, path, headers, token, status):
    before = _snapshot(console)
    sent = {**(_auth(console) if token else {}), **headers}
    r = httpx.post(console.urls.api + path, headers=sent, timeout=30)
    assert r.status_code == status, r.text
    assert r.json()["detail"]
    assert _snapshot(console) == before


def test_the_token_opens_the_api_by_header_or_by_the_cookie_of_a_first_visit(console):
    api, token = console.urls.api, console.urls.token
    assert httpx.get(api + "/api/state", timeout=30).status_code == 401
    for headers in (
        {"Authorization": f"token {token}"},
        {"Authorization": f"Bearer {token}"},
        {"X-DDPMI-Token": token},
    ):
        assert httpx.get(api + "/api/state", headers=headers, timeout=30).status_code == 200
    with httpx.Client(base_url=api, timeout=30) as browser:  # keeps cookies like a browser
        first = browser.get(f"/docs?token={token}")
        assert first.status_code == 200 and "HttpOnly" in first.headers["set-cookie"]
        assert "SameSite=Strict" in first.headers["set-cookie"]
        assert browser.get("/api/state").status_code == 200  # the cookie alone now
        # the API's own /docs page may change state (Swagger's "Try it out")
        r = browser.post("/api/release", headers={"Origin": api})
        assert r.status_code == 200, r.text


def test_the_api_websocket_checks_origin_and_token(console):
    url = console.urls.api.replace("http://", "ws://") + "/api/stream"
    with connect(url, additional_headers=_auth(console)) as ws:
        assert '"state"' in ws.recv(timeout=30)
    for kwargs in ({}, {"origin": EVIL, "additional_headers": _auth(console)}):
        with pytest.raises(InvalidStatus) as err:
            connect(url, **kwargs)
        assert err.value.response.status_code == 403


def test_the_gui_page_and_its_websocket_need_the_token_and_its_own_origin(console):
    gui = console.urls.gui.split("?")[0].rstrip("/")
    assert httpx.get(gui + "/", timeout=30).status_code == 401
    assert httpx.get(gui + "/", headers={"Host": "evil.example"}, timeout=30).status_code == 403
    first = httpx.get(console.urls.gui, timeout=30)
    assert first.status_code == 200 and "<html" in first.text.lower()
    cookie = first.headers["set-cookie"].split(";")[0]
    ws_url = gui.replace("http://", "ws://") + "/"
    protocol = [f"viser-v{__import__('viser').__version__}"]
    with connect(ws_url, origin=gui, additional_headers={"Cookie": cookie}, subprotocols=protocol):
        pass  # the console's own page, with the cookie: connected
    for origin, headers in ((EVIL, {"Cookie": cookie}), (gui, {})):
        with pytest.raises(InvalidStatus) as err:
            connect(ws_url, origin=origin, additional_headers=headers, subprotocols=protocol)
        assert err.value.response.status_code in (401, 403)


def test_docs_load_nothing_from_another_host(console):
    with httpx.Client(base_url=console.urls.api, headers=_auth(console), timeout=30) as c:
        for page in ("/docs", "/redoc"):
            html = c.get(page).text
            refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)""", html)
            assert refs and all(ref.startswith("/") for ref in refs), refs
            assert "cdn" not in html.lower() and "fonts.googleapis" not in html
            for ref in refs:
                r = c.get(ref)
                assert r.status_code == 200 and len(r.content) > 100, ref


def test_no_auth_drops_the_token_but_keeps_origin_and_host_checks(capsys):
    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    app = ConsoleApp(ConsoleConfig(method="paper", port=0, api_port=0, record=False, no_auth=True))
    try:
        urls = app.start()
        assert "--no-auth" in capsys.readouterr().err and urls.token is None
        assert "token=" not in urls.gui
        assert httpx.get(urls.api + "/api/state", timeout=30).status_code == 200
        r = httpx.post(urls.api + "/api/estop", headers={"Origin": EVIL}, timeout=30)
        assert r.status_code == 403 and not app.engine.estopped
        assert httpx.get(urls.gui, headers={"Host": "evil.example"}, timeout=30).status_code == 403
    finally:
        app.stop()


@pytest.mark.parametrize(
    ("host", "ok"),
    [
        ("127.0.0.1:8000", True),
        ("localhost", True),
        ("[::1]:8080", True),
        ("LOCALHOST:1", True),
        ("evil.example", False),
        ("127.0.0.1.evil.example:8000", False),
        ("", False),
    ],
)
def test_host_names(host, ok):
    assert AccessPolicy("t").host_ok(host) is ok


def test_origins_are_the_consoles_own_pages_only():
    policy = AccessPolicy("t", ports=(8080, 8000))
    assert policy.origin_ok("http://127.0.0.1:8080") and policy.origin_ok("http://localhost:8000")
    assert policy.origin_ok("http://[::1]:8080") and policy.origin_ok(None)
    for origin in (
        "http://127.0.0.1:9999",
        EVIL,
        "null",
        "file://",
        "http://127.0.0.1",
        "https://rerun.io",
    ):
        assert not policy.origin_ok(origin), origin
    policy.add_port(9999)
    assert policy.origin_ok("http://127.0.0.1:9999")
