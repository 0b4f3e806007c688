"""Settings of the session recorder (``--record``, queue sizes, the live viewer)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from app.backend.rerun_log.config import RerunLogConfig, ViewerConfig


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Where and how sessions are recorded."""

    root: Path = Path("recordings")
    """Parent folder: each session gets ``<root>/<UTC timestamp>-<robot>-<scene>/``."""
    directory: Path | None = None
    """Record the (first) session into exactly this folder instead (``--record DIR``); it
    must not hold a recording already."""
    rrd: bool = True
    """Also write ``session.rrd`` (the Rerun log; regenerable from the MCAP)."""
    viewer: ViewerConfig | None = None
    """Serve the live Rerun web viewer with these ports; None for files only."""
    rerun: RerunLogConfig = dataclasses.field(default_factory=RerunLogConfig)
    """What goes to Rerun and how the camera is encoded there."""
    jpeg_quality: int = 75
    """JPEG quality of ``/camera/image/compressed`` (frames that arrive as JPEG are kept)."""
    queue_size: int = 64
    """Steps that may wait for the logger (64 = 2.6 s at 25 Hz); beyond, steps are dropped."""
    strip_frames_at: float = 0.5
    """Fraction of ``queue_size`` above which frames are dropped from new steps (counted)."""
    lossless: bool = False
    """Block the caller (up to ``lossless_timeout_s``) instead of dropping steps or frames
    when the queue is full: for lockstep/headless runs whose time is simulated."""
    lossless_timeout_s: float = 10.0
    """Longest wait in lossless mode before a step is dropped after all, s."""
    flush_interval_s: float = 0.2
    """The MCAP is flushed at least this often while data is pending, s: about what a
    SIGKILL can lose (plus the steps still queued for the logger)."""
    start_timeout_s: float = 60.0
    """Longest wait for the logger process to start or open a session, s."""
    close_timeout_s: float = 30.0
    """Longest wait for the logger to drain and close a session, s."""

    def __post_init__(self) -> None:
        if self.queue_size < 2:
            raise ValueError(f"queue_size must be >= 2, got {self.queue_size}")
        if not 0.0 < self.strip_frames_at <= 1.0:
            raise ValueError(f"strip_frames_at must be in (0, 1], got {self.strip_frames_at}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        if self.flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be > 0, got {self.flush_interval_s}")
