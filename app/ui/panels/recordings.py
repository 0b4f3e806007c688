"""The *Recordings* tab: list, open one, replay it (play / pause / scrub / speed).

The replayed camera is a per-browser image node laid just in front of the live one, so a
replay in one browser leaves the others on the live view; the status block, plots and
event log of that browser follow the replay cursor until *Back to live*.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np
import viser

from app.backend.recording.index import RecordingNameError, list_recordings, resolve_recording
from app.ui.client import ClientSession
from app.ui.overlay import render_overlay
from app.ui.replay import SPEEDS, ReplayCursor, ReplayData, load_replay

log = logging.getLogger(__name__)

REPLAY_NODE = "/camera/replay"
NONE = "(none)"


class ReplayView:
    """One browser's replay: data, cursor, image node and controls."""

    def __init__(self, s: ClientSession, data: ReplayData, slider: Any, play: Any) -> None:
        self.s, self.data, self.slider, self.play_btn = s, data, slider, play
        self.cursor = ReplayCursor(data.t)
        self._lock = threading.Lock()
        self._shown = -1
        live = s.console.live
        plane = live.plane
        w, h = plane.render_size
        res = data.resolution if data.resolution[0] else plane.resolution
        scale = w / res[0]
        self.node = s.client.scene.add_image(
            REPLAY_NODE,
            np.zeros((res[1], res[0], 3), np.uint8),
            w,
            res[1] * scale,
            format="jpeg",
            jpeg_quality=live.jpeg_quality,
            cast_shadow=False,
            receive_shadow=False,
            wxyz=plane.wxyz,
            position=tuple(
                plane.pixel_to_world(
                    plane.resolution[0] / 2, plane.resolution[1] / 2, lift=0.001 * w
                )
            ),
        )
        self.frames_shown = 0

    def seek(self, k: int) -> None:
        """Scrub to row ``k``."""
        with self._lock:
            self.cursor.seek(k)

    def tick(self, dt_s: float) -> None:
        """Advance when playing and redraw when the row changed (GUI thread)."""
        with self._lock:
            self.cursor.advance(dt_s)
            k, playing = self.cursor.index, self.cursor.playing
        if k == self._shown:
            return
        self._shown = k
        d = self.data
        frame = d.frame_at(k)
        if frame is not None:
            self.node.image = render_overlay(
                frame, d.overlay_at(k), scale=self.s.console.live.scale
            )
            self.frames_shown += 1
        if int(self.slider.value) != k:  # follow play and programmatic seeks (a user's drag
            self.slider.value = k  # already holds k: no feedback loop)
        panel = self.s.panel
        lo = 0
        panel.show_plots(d.t[lo : k + 1], d.ede[lo : k + 1], d.ymm[lo : k + 1])
        panel.show_events(d.events_until(k, self.s.console.gui.events_shown))
        ede = d.ede[k]
        panel.status.content = (
            f'<div style="font-size:0.9em" data-replay="{k}"><b>REPLAY</b> {d.name}<br>'
            f"step {int(d.steps[k])} · t {d.t[k]:.2f} s · {d.state[k]} · phase {d.phase[k]} · "
            f"EDE {'–' if not np.isfinite(ede) else f'{ede:.2f}'} px</div>"
        )
        if not playing:
            self.play_btn.label = "Play"

    def close(self) -> None:
        """Remove the replay image (the live view shows again)."""
        try:
            self.node.remove()
        except Exception:  # noqa: BLE001 - the client may be gone
            pass


def build_recordings_tab(gui: viser.GuiApi, s: ClientSession) -> None:
    """Add the recordings list and the replay controls to ``gui``."""
    root = s.console.recordings_dir

    def names() -> tuple[str, ...]:
        found = tuple(r["name"] for r in list_recordings(root) if r.get("has_mcap"))
        return found or (NONE,)

    pick = gui.add_dropdown("Recording", names())
    refresh = gui.add_button("Refresh list", color="gray")
    open_btn = gui.add_button("Open for replay", color="blue")
    play = gui.add_button("Play", color="green", icon=viser.Icon.PLAYER_PLAY, disabled=True)
    slider = gui.add_slider("Step", 0, 1, 1, 0, disabled=True)
    speed = gui.add_dropdown("Speed", tuple(f"{x:g}x" for x in SPEEDS), initial_value="1x")
    back = gui.add_button("Back to live", color="gray", disabled=True)

    def on_refresh(_: Any) -> None:
        opts = names()
        pick.options = opts
        if pick.value not in opts:
            pick.value = opts[0]

    def close_replay() -> None:
        if s.replay is not None:
            s.replay.close()
            s.replay = None
        for h in (play, slider, back):
            h.disabled = True
        play.label = "Play"

    def on_open(_: Any) -> None:
        name = pick.value
        if name == NONE:
            s.notify("Replay", "No recording to open (refresh the list).", "warning")
            return
        try:
            data = load_replay(resolve_recording(root, name))
        except (RecordingNameError, FileNotFoundError, ValueError, RuntimeError) as exc:
            s.notify("Cannot open the recording", str(exc), "error", 10)
            return
        close_replay()
        slider.max = max(1, data.length - 1)
        slider.value = 0
        s.replay = ReplayView(s, data, slider, play)
        for h in (play, slider, back):
            h.disabled = False
        s.notify("Replay", f"{name}: {data.length} steps, {len(data.frames)} frames", "ok", 4)

    def on_play(_: Any) -> None:
        r = s.replay
        if r is None:
            return
        if r.cursor.playing:
            r.cursor.pause()
            play.label = "Play"
        else:
            r.cursor.speed = float(speed.value.rstrip("x"))
            r.cursor.play()
            play.label = "Pause"

    def on_slide(ev: Any) -> None:
        r = s.replay
        if r is not None and ev.client is not None:  # a user scrub, not our own update
            r.seek(int(slider.value))

    def on_speed(_: Any) -> None:
        if s.replay is not None:
            s.replay.cursor.speed = float(speed.value.rstrip("x"))

    refresh.on_click(on_refresh)
    open_btn.on_click(on_open)
    play.on_click(on_play)
    slider.on_update(on_slide)
    speed.on_update(on_speed)
    back.on_click(lambda _: close_replay())
    s.close_replay = close_replay
