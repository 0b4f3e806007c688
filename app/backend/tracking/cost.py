"""Per-frame tracking cost, for the benchmarks (``ddpmi bench sim`` calls it).

:mod:`app.backend.tracking.cost_report` prints the figures for synthetic frames.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np

from app.interfaces.camera import Frame
from app.interfaces.tracker import Tracker


def track_cost_ms(tracker: Tracker, frames: Iterable[Frame | np.ndarray]) -> float:
    """Median wall-clock cost of ``tracker.track`` per frame, ms.

    The median (not the mean) so that the first frame's full-frame search and the
    scheduler's hiccups on a shared machine do not dominate. The tracker is not reset:
    call ``tracker.reset(...)`` first if the figure should include acquisition.

    Args:
        tracker: Any :class:`~app.interfaces.tracker.Tracker`.
        frames: Frames, or ``(H, W, 3) uint8`` RGB arrays (wrapped with stamps 0, 1, ...).

    Raises:
        ValueError: no frames.
    """
    costs = []
    for i, item in enumerate(frames):
        frame = item if isinstance(item, Frame) else Frame(image=item, stamp_s=float(i), index=i)
        t0 = time.perf_counter()
        tracker.track(frame)
        costs.append(time.perf_counter() - t0)
    if not costs:
        raise ValueError("track_cost_ms needs at least one frame")
    return float(np.median(costs) * 1e3)
