"""Drive the console in Debian's headless Chromium through Playwright (tests and ``bench gui``).

Never downloads a browser: it launches ``/usr/bin/chromium`` with the flags of docs/design/console.md. :func:`pixel_to_page` finds where an image pixel appears on the page from the view
pose the console set for that browser (not from the lagging ``client.camera`` state), after
:func:`wait_view_settled` has seen the browser report that pose back.
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np

from app.ui.layout import VIEW_FOV
from app.ui.pixel import ViewerPose, project_to_screen

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
VIEWPORT = {"width": 1400, "height": 900}


def launch_browser(playwright: Any) -> Any:
    """Headless Debian Chromium (no browser download, ever)."""
    return playwright.chromium.launch(
        executable_path=CHROMIUM, headless=True, args=list(CHROMIUM_FLAGS)
    )


def open_console(browser: Any, url: str, timeout_s: float = 30.0) -> Any:
    """A new page (own context) on the console, connected, with viser's WebGL toast closed."""
    ctx = browser.new_context(viewport=VIEWPORT)
    page = ctx.new_page()
    page.goto(url)
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting...')", timeout=timeout_s * 1000
    )
    close_notifications(page)
    return page


def close_notifications(page: Any) -> None:
    """Close every notification (they sit over the canvas and would catch clicks)."""
    for _ in range(20):
        buttons = page.locator(".mantine-Notification-closeButton")
        if buttons.count() == 0:
            return
        try:
            buttons.first.click(timeout=1000)
        except Exception:  # noqa: BLE001 - it may have closed itself meanwhile
            pass
        page.wait_for_timeout(50)


def wait_for(predicate: Any, timeout_s: float, what: str, poll_s: float = 0.05) -> Any:
    """Poll ``predicate()`` until truthy; returns its value.

    Raises:
        TimeoutError: naming ``what``.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll_s)
    raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what}")


def session_for(console: Any, known: set[int], timeout_s: float = 60.0) -> Any:
    """The console's session of the browser that connected last (not in ``known``)."""

    def find() -> Any:
        new = [s for s in console.all_sessions() if s.client.client_id not in known and s.panel]
        return new[-1] if new else None

    return wait_for(find, timeout_s, "the browser's session on the console")


def canvas_box(page: Any) -> dict[str, float]:
    """Page rectangle of the 3-D canvas (the largest ``<canvas>``)."""
    boxes = page.evaluate(
        "() => Array.from(document.querySelectorAll('canvas')).map(c => {"
        "const r = c.getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width, height: r.height}})"
    )
    return max(boxes, key=lambda b: b["width"] * b["height"])


def wait_view_settled(session: Any, timeout_s: float = 90.0, quiet_s: float = 0.4) -> None:
    """Until the browser reports the preset pose back and its camera has been still.

    A wait, not a timing check: with software WebGL on two loaded cores the browser went
    13 s without reporting its camera (a fresh-clone CI run beside another), so the cap is
    generous."""

    def settled() -> bool:
        cam = session.client.camera
        if not session.view_pose:
            return False
        pos = session.view_pose[0]
        try:
            still = time.time() - cam.update_timestamp > quiet_s
            return still and np.allclose(cam.position, pos, atol=1e-6)
        except AssertionError:
            return False

    try:
        wait_for(settled, timeout_s, "the browser camera to settle on the preset view")
    except TimeoutError as exc:
        cam = session.client.camera
        raise TimeoutError(
            f"{exc}: browser at {cam.position} (updated {time.time() - cam.update_timestamp:.2f} s"
            f" ago), preset {session.view_pose[0] if session.view_pose else None}"
        ) from None


def pixel_to_page(page: Any, session: Any, u: float, v: float) -> tuple[float, float]:
    """Page coordinates (CSS px) where image pixel ``(u, v)`` is shown in this browser."""
    box = canvas_box(page)
    pos, look, up = session.view_pose
    world = session.console.live.plane.pixel_to_world(u, v)
    x, y = project_to_screen(
        world, ViewerPose(pos, look, up), VIEW_FOV, (box["width"], box["height"])
    )
    return box["x"] + x, box["y"] + y


def click_pixel(page: Any, session: Any, u: float, v: float) -> tuple[int, int]:
    """Click image pixel ``(u, v)`` the way a mouse does; returns the page pixel clicked.

    A mouse reports whole CSS pixels and viser casts the click ray through the centre of
    the reported pixel (``+0.5``), so the click goes to the screen pixel that contains the
    point: the ray then misses it by at most half a CSS pixel per axis.
    """
    x, y = pixel_to_page(page, session, u, v)
    xi, yi = math.floor(x), math.floor(y)
    page.mouse.click(xi, yi)
    return xi, yi


def click_target(
    page: Any, session: Any, console: Any, u: float, v: float, timeout_s: float = 30.0
) -> None:
    """Click a tip target at image pixel ``(u, v)`` and wait until the engine has it; a click
    that the reachable-region hint holds (far outside where the tip has been) is confirmed
    by clicking the same spot again, as the operator is told to.

    Raises:
        TimeoutError: when neither the goal nor a held click shows up in ``timeout_s``.
    """
    engine, reach = console.engine, console.live.reach

    def has_goal() -> bool:
        goal = engine.goal
        return goal is not None and math.dist(goal.gamma_d[:2], (u, v)) <= 1.0

    click_pixel(page, session, u, v)
    wait_for(lambda: has_goal() or reach.holds(session.source), timeout_s, "the click")
    if not has_goal():  # held: the same click again sends it
        click_pixel(page, session, u, v)
    wait_for(has_goal, timeout_s, "the engine to take the target")


def open_tab(page: Any, name: str) -> None:
    """Select a tab of the control panel."""
    page.get_by_role("tab", name=name, exact=True).click()
    page.wait_for_timeout(150)


def field(page: Any, label: str) -> Any:
    """The visible input whose row is labelled ``label`` (viser: label and input in one Flex row).

    viser breaks labels after a ``/`` with ``<wbr>``, which ``text-is`` does not see through:
    such a label is found by its text and its input by the label's ``for``.
    """
    row = page.locator("div.mantine-Flex-root").filter(
        has=page.locator(f"label:text-is('{label}')")
    )
    if row.count() == 0:
        lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
        return page.locator(f"[id='{lab.get_attribute('for')}']")
    return row.locator("input:not([type=hidden])").locator("visible=true").first


def fill(page: Any, label: str, text: str) -> None:
    """Replace the text of a labelled input."""
    box = field(page, label)
    box.click()
    box.press("Control+a")
    box.fill(text)


def choose(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in a labelled dropdown."""
    field(page, label).click()
    page.get_by_role("option", name=option, exact=True).click()


def notifications(page: Any) -> list[str]:
    """Texts of the notifications on screen."""
    return [t.strip() for t in page.locator(".mantine-Notification-root").all_inner_texts()]


def wait_notification(page: Any, text: str, timeout_s: float = 30.0) -> str:
    """The first notification containing ``text`` (waits for it)."""
    try:
        return wait_for(
            lambda: next((n for n in notifications(page) if text in n), None),
            timeout_s,
            f"a notification containing {text!r}",
        )
    except TimeoutError as exc:
        raise TimeoutError(f"{exc}; on screen: {notifications(page)}") from None


def screenshot(page: Any, path: str, *, clean: bool = True) -> None:
    """A screenshot; ``clean`` closes notifications and moves the pointer off any tooltip."""
    if clean:
        close_notifications(page)
    page.mouse.move(2, VIEWPORT["height"] - 2)
    page.wait_for_timeout(300)
    page.screenshot(path=path)
