"""The newest feature sample, shared by the camera loop (writer), the control step and the
viewers (readers)."""

from __future__ import annotations

import threading

from app.interfaces.features import FeatureSample


class SampleBoard:
    """One slot for the newest sample; viewers may wait for the next one."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        """Guards :attr:`sample` (held while a session's parts are swapped)."""
        self.source_lock = threading.Lock()
        """Held while the feature source is read (and while it is replaced)."""
        self.sample: FeatureSample | None = None
        """The newest sample (write under :attr:`lock`)."""
        self._ready = threading.Condition(self.lock)

    def latest(self) -> FeatureSample | None:
        """The newest sample."""
        with self.lock:
            return self.sample

    def put(self, sample: FeatureSample, *, notify: bool) -> None:
        """Publish ``sample``; ``notify`` wakes the viewers waiting in :meth:`wait`."""
        with self._ready:
            self.sample = sample
            if notify:
                self._ready.notify_all()

    def wait(self, after: int | None, timeout_s: float) -> FeatureSample | None:
        """The newest sample once its index differs from ``after``; None after ``timeout_s``."""
        with self._ready:
            self._ready.wait_for(
                lambda: self.sample is not None and self.sample.index != after,
                max(0.0, timeout_s),
            )
            s = self.sample
        return s if s is not None and s.index != after else None
