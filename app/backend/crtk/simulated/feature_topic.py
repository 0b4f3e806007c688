"""Ground-truth feature pixels over ROS: what ``ddpmi dvrk-sim`` knows and a real dVRK cannot.

The simulated PSM publishes the scene's noisy true marker pixels as a
``geometry_msgs/PolygonStamped`` (``x = u``, ``y = v`` in px, ``z = 1`` valid / ``0`` not), so
that ``ddpmi run --arm crtk --no-render`` can close the loop without rendering, as
``--arm sim --no-render`` does. :class:`TopicTruthSource` reads it as a feature source.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from app.backend.crtk import transport as tp
from app.backend.crtk.msgconv import stamp_from_dict
from app.interfaces.features import FeatureSample
from app.interfaces.tracker import PointStatus

POLYGON_STAMPED = "geometry_msgs/PolygonStamped"

#: Default topic of the simulator's ground-truth feature pixels.
TRUTH_TOPIC = "/dvrk_sim/feature_points"


def points_message(
    points: np.ndarray, resolution: tuple[int, int], stamp: dict[str, int]
) -> dict[str, Any]:
    """``(M, 2)`` px -> PolygonStamped dict; points outside the image or NaN get ``z = 0``."""
    w, h = resolution
    out = []
    for u, v in np.asarray(points, float):
        ok = bool(np.isfinite(u) and np.isfinite(v) and 0 <= u < w and 0 <= v < h)
        out.append(
            {"x": float(u) if ok else 0.0, "y": float(v) if ok else 0.0, "z": 1.0 if ok else 0.0}
        )
    return {"header": {"stamp": stamp, "frame_id": "image"}, "polygon": {"points": out}}


class TopicTruthSource:
    """A :class:`~app.interfaces.features.FeatureSource` on the simulator's truth topic.

    Args:
        transport: Open transport (not closed here).
        topic: The PolygonStamped topic.
    """

    def __init__(self, transport: tp.Transport, topic: str = TRUTH_TOPIC) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Any] | None = None
        self._count = 0
        self._read = 0
        self._sub = transport.subscribe(topic, POLYGON_STAMPED, self._on_message)

    def _on_message(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._latest = msg
            self._count += 1

    def sample(self) -> FeatureSample | None:
        with self._lock:
            msg, count = self._latest, self._count
            if msg is None or count == self._read:
                return None
            self._read = count
        pts = msg.get("polygon", {}).get("points", [])
        ok = [float(p.get("z", 0.0)) > 0.5 for p in pts]
        points = np.array([[p.get("x", np.nan), p.get("y", np.nan)] for p in pts], float).reshape(
            -1, 2
        )
        points[~np.array(ok, bool)] = np.nan
        status = tuple(PointStatus.OK if k else PointStatus.OUT_OF_FRAME for k in ok)
        stamp = stamp_from_dict(msg.get("header", {}).get("stamp", 0))
        return FeatureSample(points, status, stamp, None, count)

    def close(self) -> None:
        self._sub.close()
