"""Nobody else on the network gets in: every server binds 127.0.0.1 unless a host is given,
binding elsewhere prints a warning, no share tunnel, and the recordings API refuses path
traversal and names outside the recordings folder."""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import pathlib

import pytest

from app.backend.api.netsafety import is_loopback, warn_if_public
from app.backend.api.server import ApiServer, create_app

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _configs():
    """Every server's config with a host field, and the field's default."""
    from app.backend.rerun_log.config import ViewerConfig
    from app.ui.config import ConsoleConfig

    return [(ConsoleConfig, "host"), (ViewerConfig, "host")]


@pytest.mark.parametrize(("cls", "field"), _configs())
def test_every_server_defaults_to_loopback(cls, field):
    default = {f.name: f.default for f in dataclasses.fields(cls)}[field]
    assert default == "127.0.0.1"


def test_every_server_constructor_defaults_to_loopback():
    from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer

    for fn in (ApiServer.__init__, RosbridgeServer.__init__):
        assert inspect.signature(fn).parameters["host"].default == "127.0.0.1"


def test_an_api_on_loopback_is_silent_and_elsewhere_warns(capsys):
    assert not warn_if_public("API", "127.0.0.1") and not warn_if_public("API", "::1")
    assert capsys.readouterr().err == ""
    for host in ("0.0.0.0", "192.168.1.20", "::", "example.org"):
        assert not is_loopback(host)
        assert warn_if_public("API", host)
        err = capsys.readouterr().err
        assert "WARNING" in err and host in err and "authentication" in err


def test_the_api_server_warns_when_bound_publicly(capsys):
    server = ApiServer(create_app(_NoEngine()), host="0.0.0.0", port=0)
    assert "WARNING: the API binds 0.0.0.0" in capsys.readouterr().err
    del server


def test_no_share_tunnel_anywhere():
    """viser's ``request_share_url`` opens a public tunnel: nothing calls it, and the console
    replaces it (a browser's share request is refused) and hides the share button."""
    calls = []
    for base in ("app", "sim"):
        for path in (ROOT / base).rglob("*.py"):
            if "request_share_url(" in path.read_text():
                calls.append(str(path.relative_to(ROOT)))
    assert calls == []
    from app.ui import console

    src = inspect.getsource(console)
    assert "request_share_url = refuse_share_url" in src and "show_share_button=False" in src
    assert console.refuse_share_url("anything") is None


class _NoEngine:
    """Enough of an engine for the recordings routes (which never touch it)."""


@pytest.fixture
def client(tmp_path):
    root = tmp_path / "recordings"
    root.mkdir()
    (root / "20260101T000000Z-a").mkdir()
    (root / "20260101T000000Z-a" / "manifest.json").write_text(json.dumps({"robot": "cm3"}))
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "manifest.json").write_text(json.dumps({"robot": "stolen"}))
    os.symlink(secret, root / "link-out")
    from fastapi.testclient import TestClient

    with TestClient(create_app(_NoEngine(), recordings_dir=root)) as c:
        yield c


def test_a_recording_inside_the_folder_is_served(client):
    r = client.get("/api/recordings/20260101T000000Z-a")
    assert r.status_code == 200 and r.json()["manifest"] == {"robot": "cm3"}
    names = [x["name"] for x in client.get("/api/recordings").json()]
    assert names == ["20260101T000000Z-a"]  # the symlink leaving the folder is not listed


@pytest.mark.parametrize(
    "name",
    [
        "..",
        "...",
        "..%2F..%2Fetc",
        "%2E%2E",
        "%2e%2e%2fsecret",
        "..%5csecret",
        "link-out",
        "%2Fetc%2Fpasswd",
        ".hidden",
        "a%00b",
        "~root",
        "C:%5Cwindows",
        "x" * 300,
    ],
)
def test_traversal_and_names_outside_the_folder_are_refused(client, name):
    r = client.get(f"/api/recordings/{name}")
    assert r.status_code in (400, 404), r.text
    assert "stolen" not in r.text and "root:" not in r.text
    if r.status_code == 400:
        assert "recording" in r.json()["detail"]


def test_path_segments_never_reach_the_filesystem(client):
    for path in (
        "/api/recordings/../../etc/passwd",
        "/api/recordings/a/../../secret",
        "/api/recordings//etc/passwd",
    ):
        r = client.get(path)
        assert r.status_code in (400, 404, 405) and "stolen" not in r.text


def test_the_rerun_viewer_port_is_not_rosbridges():
    from app.backend.crtk.simulated.rosbridge_server import RosbridgeServer
    from app.backend.rerun_log.config import ViewerConfig
    from app.ui.config import ConsoleConfig

    rosbridge = inspect.signature(RosbridgeServer.__init__).parameters["port"].default
    assert rosbridge == 9090
    assert ViewerConfig().web_port == ConsoleConfig().rerun_port == 9877 != rosbridge


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_the_console_process_tree_listens_on_loopback_only(tmp_path):
    """The whole console with its defaults (GUI, API, recorder with the live Rerun viewer: the
    logger process and the web viewer's own process): every listening socket is loopback."""
    import psutil

    from app.ui.config import ConsoleConfig
    from app.ui.launch import ConsoleApp

    cfg = ConsoleConfig(
        method="paper",
        port=0,
        api_port=0,
        rerun_port=_free_port(),
        rerun_grpc_port=_free_port(),
        recordings=tmp_path,
    )
    app = ConsoleApp(cfg)
    try:
        urls = app.start()
        assert urls.rerun is not None, urls.rerun_note  # the live viewer runs
        tree = [psutil.Process(), *psutil.Process().children(recursive=True)]
        listening = {
            (p.pid, p.name(), c.laddr.ip, c.laddr.port)
            for p in tree
            for c in p.net_connections("inet")
            if c.status == psutil.CONN_LISTEN
        }
        ports = {port for *_, port in listening}
        assert {cfg.rerun_port, cfg.rerun_grpc_port, app.api.port, app.console.port} <= ports
        assert all(is_loopback(ip) for _, _, ip, _ in listening), listening
    finally:
        app.stop()
