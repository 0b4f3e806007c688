"""Fault injectors: real wrappers around the real feature source and the real arm.

:class:`FaultySource` passes every sample of the wrapped source through, except while a
fault is armed, when it corrupts the samples the way a tracker or a camera fails:

* ``lost``: the goal markers come back with status LOST and NaN (a marker out of sight);
* ``swap``: two markers exchange positions, both still flagged OK (a tracker mix-up);
* ``outliers``: every point is displaced by 20-60 px, still flagged OK (a glitched frame);
* ``nan``: NaN coordinates flagged OK (a broken tracker that claims success);
* ``drop``: no sample at all (a dropped frame);
* ``latency``: samples come out ``frames`` control periods late (a slow camera pipeline).

:class:`FaultyArm` delegates to a real arm and can freeze its feedback (stale
``measured_js``, as when a link stops delivering) or make ``servo_jp`` raise.
"""

from __future__ import annotations

import collections
import time
from typing import Any

import numpy as np

from app.interfaces.arm import ArmFault, JointState
from app.interfaces.features import FeatureSample
from app.interfaces.tracker import PointStatus

FAULTS = ("lost", "swap", "outliers", "nan", "drop", "latency")


class FaultySource:
    """A :class:`~app.interfaces.features.FeatureSource` that corrupts samples on request."""

    def __init__(self, inner: Any, markers: tuple[int, ...], seed: int = 0) -> None:
        """Args:
        inner: the real source.
        markers: indices of the goal's markers (``lost`` and ``swap`` act on them).
        seed: outlier directions.
        """
        self.inner = inner
        self.markers = markers
        self.rng = np.random.default_rng(seed)
        self.fault: str | None = None
        self.remaining = 0
        self.delay = 0
        self._line: collections.deque[FeatureSample] = collections.deque()
        self.corrupted = 0
        """Samples corrupted (or withheld) so far."""

    def inject(self, fault: str, samples: int, *, delay: int = 0) -> None:
        """Corrupt the next ``samples`` samples with ``fault`` (``latency``: ``delay`` periods)."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; one of {FAULTS}")
        self.fault, self.remaining, self.delay = fault, samples, delay

    def _corrupt(self, s: FeatureSample) -> FeatureSample | None:
        pts = np.array(s.points, dtype=float)
        status = list(s.status)
        f = self.fault
        if f == "drop":
            return None
        if f == "lost":
            for i in self.markers:
                pts[i], status[i] = np.nan, PointStatus.LOST
        elif f == "swap":
            i = self.markers[-1]
            j = i - 1 if i > 0 else i + 1
            pts[[i, j]] = pts[[j, i]]
        elif f == "outliers":
            ang = self.rng.uniform(0, 2 * np.pi, len(pts))
            r = self.rng.uniform(20.0, 60.0, len(pts))
            pts += np.c_[r * np.cos(ang), r * np.sin(ang)]
        elif f == "nan":
            pts[list(self.markers)] = np.nan
        return s._replace(points=pts, status=tuple(status))

    def sample(self) -> FeatureSample | None:
        """The wrapped source's sample, corrupted while a fault is armed."""
        s = self.inner.sample()
        if self.fault == "latency" and self.remaining > 0:
            self.remaining -= 1
            self.corrupted += 1
            if s is not None:
                self._line.append(s)
            return self._line.popleft() if len(self._line) > self.delay else None
        self._line.clear()  # the pipeline caught up: the newest frame again
        if s is None or self.fault is None or self.remaining <= 0:
            return s
        self.remaining -= 1
        self.corrupted += 1
        return self._corrupt(s)

    def close(self) -> None:
        """Close the wrapped source."""
        self.inner.close()


class FaultyArm:
    """A real arm whose feedback can go stale and whose link can fail."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self._frozen: tuple[JointState, JointState] | None = None
        self.servo_error: str | None = None
        """When set, ``servo_jp`` raises :class:`ArmFault` with this message."""
        self.servo_calls = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def freeze_feedback(self, age_s: float = 0.0) -> None:
        """From now on report the current joint states, ``age_s`` old and never refreshed."""
        m, s = self.inner.measured_js(), self.inner.setpoint_js()
        t = time.monotonic() - age_s
        self._frozen = (
            JointState(m.name, m.position.copy(), m.stamp_s, t),
            JointState(s.name, s.position.copy(), s.stamp_s, t),
        )

    def thaw(self) -> None:
        """Fresh feedback again."""
        self._frozen = None

    def measured_js(self) -> JointState:
        return self.inner.measured_js() if self._frozen is None else self._frozen[0]

    def setpoint_js(self) -> JointState:
        return self.inner.setpoint_js() if self._frozen is None else self._frozen[1]

    def servo_jp(self, q: np.ndarray) -> None:
        self.servo_calls += 1
        if self.servo_error is not None:
            raise ArmFault(self.servo_error)
        self.inner.servo_jp(q)
