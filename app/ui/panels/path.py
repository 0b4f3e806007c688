"""The moving target in the *Goal* tab: draw a path by clicks, load or save a path file, send it.

In the ``path`` click mode every click adds a vertex (drawn white over the image); the
vertices are time-stamped at the chosen speed (:mod:`app.ui.path_draft`). *Send path*
submits ``SetPath`` (dynamic Broyden or the static loop, by the toggle); the engine first
converges on the path's start, then follows it, and the status shows the tracking error.
Files are the CSV / JSON formats of :mod:`app.backend.goals.paths`: *Load path file* uploads one
from the browser into the draft, *Save path file* downloads the draft (or the path being
followed) as CSV.
"""

from __future__ import annotations

import pathlib
import tempfile
from typing import Any

import viser

from app.backend.engine import commands as c
from app.backend.goals.paths import PathError, TargetPath, parse_path, save_path
from app.ui.client import ClientSession
from app.ui.path_draft import SPEED_RANGE_PX_S

#: Largest path file accepted from a browser, bytes.
MAX_UPLOAD_BYTES = 1_000_000


def parse_upload(name: str, content: bytes) -> TargetPath:
    """A path from an uploaded file (format by suffix, ``.csv`` or ``.json``).

    Raises:
        PathError: too large, not UTF-8 text, unknown suffix, or malformed (names the file).
    """
    fmt = pathlib.PurePath(name).suffix.lower().lstrip(".")
    if fmt not in ("csv", "json"):
        raise PathError(f"{name}: path files end in .csv or .json")
    if len(content) > MAX_UPLOAD_BYTES:
        raise PathError(f"{name}: larger than {MAX_UPLOAD_BYTES // 1000} kB")
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError:
        raise PathError(f"{name}: not UTF-8 text") from None
    return parse_path(text, fmt, name)


def path_csv(path: TargetPath) -> bytes:
    """The CSV file of ``path`` (the format of :func:`app.backend.goals.paths.save_path`)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "path.csv"
        save_path(path, out)
        return out.read_bytes()


def build_path_section(gui: viser.GuiApi, s: ClientSession) -> None:
    """The path folder, in the current container."""
    engine = s.console.engine
    tool = s.tool
    drawable = engine.snapshot(events=0).point_dim == 2
    with gui.add_folder("Path: a moving target"):
        info = gui.add_markdown(tool.path.summary(5.0, drawable=drawable))
        speed = gui.add_number(
            "Speed (px/s)",
            5.0,
            min=SPEED_RANGE_PX_S[0],
            max=SPEED_RANGE_PX_S[1],
            step=0.5,
            hint="Drawn paths are timed at this speed",
        )
        dynamic = gui.add_checkbox(
            "Dynamic Broyden",
            True,
            hint="Feed-forward of the path's velocity (off: the static loop)",
        )
        send = gui.add_button("Send path", color="violet", icon=viser.Icon.ROUTE)
        clear = gui.add_button("Clear path draft", color="gray")
        upload = gui.add_upload_button(
            "Load path file", mime_type=".csv,.json", icon=viser.Icon.UPLOAD
        )
        save = gui.add_button("Save path file", color="gray", icon=viser.Icon.DOWNLOAD)
    s.register(speed, dynamic, send, clear, upload, save)

    def show() -> None:
        info.content = tool.path.summary(speed.value, drawable=drawable)
        s.console.show_draft(s)

    def on_send(_: Any) -> None:
        try:
            rows = tool.path.rows(speed.value)
        except ValueError as exc:
            s.notify("Path refused", str(exc), "error", 8)
            return

        def accepted() -> None:
            tool.path.clear()
            show()

        s.submit(
            c.SetPath(points=rows, dynamic=bool(dynamic.value), source=s.source),
            ok="=",
            on_ok=accepted,
        )

    def on_clear(_: Any) -> None:
        tool.path.clear()
        show()

    def on_upload(_: Any) -> None:
        f = upload.value
        try:
            path = parse_upload(f.name, f.content)
        except PathError as exc:
            s.notify("Path file refused", str(exc), "error", 10)
            return
        tool.path.load(path)
        tool.set_mode("path")
        show()
        s.notify(
            "Path loaded",
            f"{f.name}: {tool.path.summary(speed.value)} Send path to follow it.",
            "ok",
            5,
        )

    def on_save(_: Any) -> None:
        try:
            path = (
                tool.path.target_path(speed.value)
                if len(tool.path)
                else engine.snapshot(events=0).path
            )
        except (ValueError, PathError) as exc:
            s.notify("Nothing saved", str(exc), "error", 8)
            return
        if path is None:
            s.notify("Nothing saved", "no path drawn and none being followed", "warning", 6)
            return
        s.client.send_file_download("path.csv", path_csv(path), save_immediately=True)

    send.on_click(on_send)
    clear.on_click(on_clear)
    upload.on_upload(on_upload)
    save.on_click(on_save)
    speed.on_update(lambda _: show())

    def after_click() -> None:
        if tool.mode == "path":
            show()

    s.after_click.append(after_click)
