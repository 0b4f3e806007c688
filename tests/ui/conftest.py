"""Shared fixtures of the console tests: one headless Chromium, one console per module.

The browser is Debian's ``/usr/bin/chromium`` driven by Playwright (never a download);
screenshots go to ``test-artifacts/ui/`` (git-ignored).
"""

from __future__ import annotations

import pathlib
import socket

import pytest

import sim  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)

ARTIFACTS = pathlib.Path(__file__).resolve().parents[2] / "test-artifacts" / "ui"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def free_port():
    """A function returning a TCP port that was free a moment ago (for servers that cannot
    take port 0, such as the Rerun viewer)."""
    return _free_port


@pytest.fixture(scope="session")
def chromium():
    """One headless Chromium for the whole test session."""
    pw_api = pytest.importorskip("playwright.sync_api")
    if not pathlib.Path("/usr/bin/chromium").exists():
        pytest.skip("Debian chromium is not installed (make system installs it)")
    from app.ui.browser_driver import launch_browser

    with pw_api.sync_playwright() as pw:
        browser = launch_browser(pw)
        yield browser
        browser.close()


@pytest.fixture(scope="session")
def artifacts() -> pathlib.Path:
    """Folder for screenshots."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


def _start_console(**overrides):
    """A started console for a browser test module (the caller stops it).

    Other test suites share the two cores: late camera frames are allowed for, the image is
    refreshed at half rate to leave the CPU to the simulator (software WebGL is costly), and
    "rapid" clicks are widened to 1.5 s (a loaded browser needs up to a second per click).
    Method "paper": the "ddpmi" preset does not converge on cm3 shape goals in real time (it
    does in lockstep); see docs/console.md, "Limitations".
    """
    from app.backend.engine.config import EngineConfig
    from app.ui.config import ConsoleConfig, GuiConfig
    from app.ui.launch import ConsoleApp

    engine = EngineConfig(tracking_timeout_s=5.0, max_frame_latency_s=0.5)
    gui = GuiConfig(image_hz=12.5, status_hz=6.25, rapid_click_s=1.5)
    app = ConsoleApp(
        ConsoleConfig(
            **{
                "method": "paper",
                "port": 0,
                "api_port": 0,
                "engine": engine,
                "gui": gui,
                **overrides,
            }
        )
    )
    app.start()
    return app


def _operator(app, chromium):
    """``(page, session)`` of the first browser on ``app``, once it holds control."""
    from app.ui import browser_driver as bd

    page = bd.open_console(chromium, app.urls.gui)
    session = bd.session_for(app.console, set())
    bd.wait_for(
        lambda: app.engine.arbiter.holder == session.source, 30, "the first browser to get control"
    )
    bd.wait_view_settled(session)
    return page, session


@pytest.fixture(scope="session")
def start_console():
    """``start_console(**ConsoleConfig overrides) -> ConsoleApp``, started (stop it yourself)."""
    return _start_console


@pytest.fixture(scope="session")
def operator():
    """``operator(app, chromium) -> (page, session)``: the first browser, holding control."""
    return _operator


@pytest.fixture(scope="module")
def ui(app, chromium, operator):
    """The operator's page and its session on the module's console (``app``, defined by
    each test module)."""
    page, session = operator(app, chromium)
    yield page, session
    page.context.close()
