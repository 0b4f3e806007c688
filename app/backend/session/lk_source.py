"""Camera frames through Lucas-Kanade, from points the operator (or the simulator) picked.

The paper's tracker: the operator assigns feature points on the instrument in the image and
pyramidal LK follows them (:class:`~app.backend.tracking.LucasKanadeTracker`). Points can be
(re)picked at any time (:meth:`LKSource.pick`): they are placed on the frame the operator
saw (the last one delivered) and followed from the next frame on, so nothing is lost between
the click and the first tracked frame. Until points exist a sample carries none (no goal can
be set). The camera's own events (lost, reconnected, end of file) are passed on through
:meth:`LKSource.drain_events` for the engine's event log.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from app.backend.session.picked_points import check_points, picked_roles, point_names
from app.backend.tracking.lk import LucasKanadeConfig, LucasKanadeTracker
from app.interfaces.camera import Camera, Frame
from app.interfaces.features import FeatureSample


class LKSource:
    """A camera and an LK tracker on picked points; a :class:`FeatureSource`.

    Args:
        camera: Any :class:`~app.interfaces.camera.Camera`.
        points: Initial points ``((u, v), ...)`` px, base to tip, or None.
        initial: Called once with the first frame when ``points`` is None: the points to
            start from, e.g. the simulator's true projections (as an operator's pick would
            be), or None to wait for a pick.
        config: LK parameters.
        label: What the camera is, for the GUI (e.g. ``"opencv:clip.mp4"``).
        names: Names of the initial points (e.g. the simulator's markers); picks are
            named ``p1..pn``.
        roles: Goal roles of the initial points (default :func:`picked_roles`).
    """

    kind = "camera"
    tracker_name = "lk"

    def __init__(
        self,
        camera: Camera,
        points: tuple[tuple[float, float], ...] | None = None,
        *,
        initial: Callable[[Frame], np.ndarray | None] | None = None,
        config: LucasKanadeConfig | None = None,
        label: str = "",
        names: tuple[str, ...] | None = None,
        roles: dict[str, tuple[int, ...]] | None = None,
    ) -> None:
        self.camera = camera
        self.config = config or LucasKanadeConfig()
        self.camera_label = label
        self._lock = threading.Lock()
        self._initial = initial if points is None else None
        self._tracker: LucasKanadeTracker | None = None
        self._pending: np.ndarray | None = None
        self._last: Frame | None = None
        self._names: tuple[str, ...] = ()
        self._roles: dict[str, tuple[int, ...]] = {}
        self._given = (names, roles)
        self._picks = 0
        self._picked: tuple[tuple[float, float], ...] = ()
        if points is not None:
            self._set(np.asarray(check_points(points), dtype=float), *self._given)

    # ------------------------------------------------------------------ points
    @property
    def names(self) -> tuple[str, ...]:
        """Names of the current points (empty before a pick)."""
        return self._names

    @property
    def roles(self) -> dict[str, tuple[int, ...]]:
        """Goal roles of the current points (empty before a pick)."""
        return dict(self._roles)

    @property
    def picked(self) -> tuple[tuple[float, float], ...]:
        """The points of the last pick as given, px (empty before one)."""
        return self._picked

    @property
    def picks(self) -> int:
        """How many times points were set (0: none yet)."""
        return self._picks

    def pick(self, points: tuple[tuple[float, float], ...]) -> None:
        """Track ``points`` px (base to tip) from the last delivered frame on."""
        pts = np.asarray(check_points(points, self.camera.resolution), dtype=float)
        with self._lock:
            self._set(pts, None, None)

    def _set(
        self,
        pts: np.ndarray,
        names: tuple[str, ...] | None,
        roles: dict[str, tuple[int, ...]] | None,
    ) -> None:
        self._tracker = LucasKanadeTracker(len(pts), self.config)
        self._tracker.reset(pts)
        given = names is not None and len(names) == len(pts)
        self._names = names if given and names is not None else point_names(len(pts))
        self._roles = dict(roles) if given and roles is not None else picked_roles(len(pts))
        self._picks += 1
        self._picked = tuple((float(u), float(v)) for u, v in pts)
        if self._last is not None:  # anchor the points on the frame they were picked on
            self._tracker.track(self._last)

    # ------------------------------------------------------------------ source
    def sample(self) -> FeatureSample | None:
        """Read the newest frame and track it (thread-safe)."""
        with self._lock:
            frame = self.camera.read()
            if frame is None:
                return None
            if self._tracker is None and self._initial is not None:
                start, self._initial = self._initial(frame), None
                if start is not None:
                    self._set(np.asarray(start, dtype=float), *self._given)
            self._last = frame
            if self._tracker is None:
                return FeatureSample(np.zeros((0, 2)), (), frame.stamp_s, frame, frame.index)
            result = self._tracker.track(frame)
        return FeatureSample(result.points, result.status, frame.stamp_s, frame, frame.index)

    def drain_events(self) -> list:
        """The camera's events since the last call (an OpenCV camera's; others have none)."""
        drain = getattr(self.camera, "drain_events", None)
        return list(drain()) if drain is not None else []

    def close(self) -> None:
        """Close the camera."""
        self.camera.close()
