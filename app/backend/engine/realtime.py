"""The engine's threads: the control loop (one step per period) and, in real time, the
camera loop (the newest frame tracked at the camera's rate)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from app.interfaces.features import FeatureSample

log = logging.getLogger(__name__)


class RealTimeLoops:
    """Runs ``step`` every ``period_s`` and, when started with a camera, ``read`` at
    ``camera_hz`` handing each sample to ``on_sample``."""

    def __init__(
        self,
        step: Callable[[], object],
        period_s: float,
        read: Callable[[], FeatureSample | None],
        on_sample: Callable[[FeatureSample], None],
        camera_hz: float,
    ) -> None:
        self._step, self._period_s = step, period_s
        self._read, self._on_sample, self._camera_hz = read, on_sample, camera_hz
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._camera_thread: threading.Thread | None = None

    @property
    def started(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._thread is not None

    @property
    def alive(self) -> bool:
        """True while the control-loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def start(self, *, camera: bool) -> None:
        """Start the control loop, and the camera loop when ``camera``; no-op when started."""
        if self._thread is not None:
            return
        self._running.set()
        if camera:
            self._camera_thread = threading.Thread(
                target=self._camera_loop, name="ddpmi-camera", daemon=True
            )
            self._camera_thread.start()
        self._thread = threading.Thread(
            target=self._control_loop, name="ddpmi-control", daemon=True
        )
        self._thread.start()

    def stop(self, timeout_s: float) -> None:
        """Stop and join both threads."""
        self._running.clear()
        for t in (self._thread, self._camera_thread):
            if t is not None:
                t.join(timeout=timeout_s)
        self._thread = self._camera_thread = None

    def _control_loop(self) -> None:
        period = self._period_s
        deadline = time.monotonic()
        while self._running.is_set():
            self._step()
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # late (load, homing): a full period from now; catching up would burst
                deadline = time.monotonic() + period
                time.sleep(period)

    def _camera_loop(self) -> None:
        period = 1.0 / self._camera_hz
        deadline = time.monotonic()
        while self._running.is_set():
            try:
                sample = self._read()
            except Exception as exc:  # noqa: BLE001 - a camera error is reported, not fatal here
                log.error("camera/tracker failed: %s", exc)
                sample = None
            if sample is not None:
                self._on_sample(sample)
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                deadline = time.monotonic()
