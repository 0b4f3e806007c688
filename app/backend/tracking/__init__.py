"""Feature trackers: coloured markers (simulation, marked tools) and Lucas-Kanade (real video).

Both implement :class:`app.interfaces.tracker.Tracker` and report a status per point instead of a
wrong position.
"""

from __future__ import annotations

from app.backend.tracking.color import ColorMarker as ColorMarker
from app.backend.tracking.cost import track_cost_ms as track_cost_ms
from app.backend.tracking.lk import LucasKanadeConfig as LucasKanadeConfig
from app.backend.tracking.lk import LucasKanadeTracker as LucasKanadeTracker
from app.backend.tracking.lk import Redetector as Redetector
from app.backend.tracking.lk import TrackerRedetector as TrackerRedetector
from app.backend.tracking.markers import MarkerTracker as MarkerTracker
from app.backend.tracking.markers import MarkerTrackerConfig as MarkerTrackerConfig

__all__ = [
    "ColorMarker",
    "LucasKanadeConfig",
    "LucasKanadeTracker",
    "MarkerTracker",
    "MarkerTrackerConfig",
    "Redetector",
    "TrackerRedetector",
    "track_cost_ms",
]
