"""Rolling EDE / YMM series for the live plots (a bounded deque sampled at the plot rate)."""

from __future__ import annotations

import collections
import math
import threading

import numpy as np


class RollingSeries:
    """``(t, ede, ymm)`` samples, at most ``maxlen`` of them (oldest dropped)."""

    def __init__(self, maxlen: int) -> None:
        if maxlen < 2:
            raise ValueError(f"maxlen must be >= 2, got {maxlen}")
        self._data: collections.deque[tuple[float, float, float]] = collections.deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self._last_step: int | None = None

    def add(self, step: int, t_s: float, ede: float, ymm: float) -> bool:
        """Append one sample unless ``step`` was already added; True if appended."""
        with self._lock:
            if step == self._last_step:
                return False
            self._last_step = step
            self._data.append((float(t_s), float(ede), float(ymm)))
            return True

    def clear(self) -> None:
        """Forget every sample (a new session)."""
        with self._lock:
            self._data.clear()
            self._last_step = None

    def __len__(self) -> int:
        return len(self._data)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, ede, ymm)`` float64 arrays of equal length (NaN where undefined)."""
        with self._lock:
            if not self._data:
                z = np.zeros(0)
                return z, z, z
            a = np.asarray(self._data, dtype=np.float64)
        return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy()


def finite_or_nan(x: float) -> float:
    """``x`` when finite, else NaN (uPlot draws gaps for NaN)."""
    return x if math.isfinite(x) else float("nan")
