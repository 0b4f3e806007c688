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
