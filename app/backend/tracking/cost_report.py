"""Tracking cost on synthetic frames: ``python -m app.backend.tracking.cost_report`` prints JSON.

Four bands in the simulator's colours at 320x240 and 640x480, circling at about 2 px per
frame (scaled with the resolution), so the marker tracker runs in its steady windowed mode
after the first frame (``marker_full_frame_ms``: the full-frame search that acquisition and
the fallback use, every frame); LK follows five background points clear of the bands on the same
frames. ``ok_fraction`` says how many points were reported OK (a cost figure of a tracker
that lost everything would mean nothing).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from app.backend.cli import json_out
from app.backend.cli.args import parse
from app.backend.tracking.color import ColorMarker
from app.backend.tracking.cost import track_cost_ms
from app.backend.tracking.lk import LucasKanadeTracker
from app.backend.tracking.markers import MarkerTracker
from app.backend.tracking.synthetic import MARKER_RGB, Band, marker_frame, textured_background
from app.interfaces.camera import Frame
from app.interfaces.tracker import Tracker, TrackResult


def moving_band_frames(width: int, height: int, count: int, seed: int = 0) -> list[Frame]:
    """``count`` frames with the four simulator band colours circling (radius 20 px at
    320x240, period 60 frames: about 2 px per frame), always inside the image."""
    background = textured_background(width, height, seed)
    scale = width / 320
    start = np.array([[0.30, 0.55], [0.45, 0.50], [0.60, 0.45], [0.75, 0.40]]) * (width, height)
    phase = np.arange(4) * np.pi / 2
    frames = []
    for k in range(count):
        angle = 2 * np.pi * k / 60 + phase
        centres = start + 20.0 * scale * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        bands = [
            Band(tuple(c), rgb, 6.0 * scale, 3.0 * scale, 60.0)
            for c, rgb in zip(centres, MARKER_RGB.values(), strict=True)
        ]
        frames.append(marker_frame(width, height, bands, background=background, index=k))
    return frames


def measure(resolutions: Sequence[tuple[int, int]], count: int) -> dict:
    """``{"marker_ms": {"320x240": ..}, "lk_ms": {..}, "ok_fraction": {..}}`` per resolution."""
    out: dict[str, dict] = {
        "marker_ms": {},
        "marker_full_frame_ms": {},
        "lk_ms": {},
        "ok_fraction": {},
    }
    markers = [ColorMarker.from_rgb(k, v) for k, v in MARKER_RGB.items()]
    for width, height in resolutions:
        key = f"{width}x{height}"
        frames = moving_band_frames(width, height, count)
        seeds = np.array([[0.2, 0.15], [0.4, 0.85], [0.5, 0.15], [0.6, 0.85], [0.8, 0.15]])
        seeds = seeds * (width, height)

        def lk_tracker(seeds: np.ndarray = seeds) -> LucasKanadeTracker:
            lk = LucasKanadeTracker(len(seeds))
            lk.reset(seeds)
            return lk

        out["marker_ms"][key] = round(track_cost_ms(MarkerTracker(markers), frames), 4)
        acquire = _Acquiring(MarkerTracker(markers))
        out["marker_full_frame_ms"][key] = round(track_cost_ms(acquire, frames), 4)
        out["lk_ms"][key] = round(track_cost_ms(lk_tracker(), frames), 4)
        out["ok_fraction"][key] = {
            "marker": _ok_fraction(MarkerTracker(markers), frames),
            "lk": _ok_fraction(lk_tracker(), frames),
        }
    return out


class _Acquiring:
    """A marker tracker that forgets its history before every frame: full-frame search only."""

    def __init__(self, tracker: MarkerTracker) -> None:
        self.tracker = tracker
        self.num_points = tracker.num_points

    def track(self, frame: Frame) -> TrackResult:
        self.tracker.reset()
        return self.tracker.track(frame)

    def reset(self, points: np.ndarray | None = None) -> None:
        self.tracker.reset(points)


def _ok_fraction(tracker: Tracker, frames: Sequence[Frame]) -> float:
    """Fraction of points reported OK over ``frames``."""
    return round(float(np.mean([tracker.track(f).valid.mean() for f in frames])), 4)


@dataclasses.dataclass(frozen=True)
class CostArgs:
    """Per-frame tracking cost on synthetic frames."""

    frames: int = 200
    """Frames per resolution."""
    json: bool = True
    """Accepted for symmetry with ``ddpmi bench``; the output is always one JSON object."""


def main(argv: list[str] | None = None) -> int:
    """Print one JSON object: per-frame ms of each tracker per resolution, and ``frames``."""
    args = parse(CostArgs, argv, "python -m app.backend.tracking.cost_report")
    result = measure([(320, 240), (640, 480)], args.frames)
    result["frames"] = args.frames
    print(json_out.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(json_out.run_json(main, sys.argv[1:]))  # always one JSON object
