"""``EngineConfig``: rates, timeouts, watchdog thresholds and modes of the session engine."""

from __future__ import annotations

import dataclasses
import math

CONSOLE_CONTROL_HZ = 25.0
"""The console's control rate, Hz: the camera's frame rate. The paper's 15 Hz was MATLAB's
limit; with the lag-compensated step a click converges sooner at 25 Hz (`ddpmi bench reach
--robots endowrist5 --scenes free --control-hz 15 25`: median 4.70 s at 15 Hz, 3.99 s at 25 Hz;
docs/benchmarks.md). Headless runs and the battery keep 15 Hz (steps comparable to the paper)."""


@dataclasses.dataclass(frozen=True)
class EngineConfig:
    """Rates, timeouts and modes of the session engine."""

    control_hz: float = 15.0
    """Control-loop rate, Hz (the paper's 15 Hz)."""
    camera_hz: float = 25.0
    """Camera/tracking rate in real-time mode, Hz (the paper's 25 Hz)."""
    tracking_timeout_s: float = 1.0
    """Tracking lost longer than this while running -> FAULT, s (shorter losses only hold)."""
    camera_stall_fault_s: float = 5.0
    """Real time: no camera read completed for this long (a hung driver) -> FAULT, s. A
    camera whose reads come back empty is lost after ``tracking_timeout_s`` of reads; one
    whose reads are slow but bring frames (a loaded machine) is neither."""
    frame_gap_report_s: float = 0.25
    """A gap without new camera frames is reported once it lasts this long, s (shorter gaps
    only hold: a frame late by one period under load is not worth an operator's attention)."""
    converged_resume_factor: float = 2.0
    """In CONVERGED, control resumes only when EDE exceeds this many ε (hysteresis)."""
    event_history: int = 500
    """Events kept for ``recent_events`` (the API and GUI show them)."""
    method: str = "ddpmi"
    """Controller preset name, stored with the session (`ddpmi`, `paper`, ...)."""
    feedback_timeout_s: float = 0.25
    """Arm feedback (``measured_js``/``setpoint_js``) older than this holds the arm, s
    (the dVRK publishes at 100 Hz; the simulator's is always fresh)."""
    feedback_fault_s: float = 2.0
    """Arm feedback stale for longer than this while running -> FAULT, s."""
    max_point_jump_px: float = 12.0
    """A goal point moving further than this in one control period is implausible (a
    swapped marker, a frame of outliers): hold, no Jacobian update. px at 320 px image
    width (scaled with the width); 0: off. Robot motion is <= 4.5 px per step at 320 px."""
    max_frame_latency_s: float = 0.1
    """A frame later than usual by more than this is stale: hold, s. Its age is the arm's
    clock when the camera loop asked for it minus the frame's stamp: the camera's and the
    link's delay, not the time our own rendering, tracking and scheduling took on a loaded
    machine; constant clock offsets and steady delays do not count; 0: off."""
    jump_confirm_frames: int = 3
    """Consecutive consistent frames after which a jump is accepted as the new position."""
    unreachable_window_s: float = 15.0
    """Active control for this long without ``unreachable_progress`` of EDE improvement ->
    the goal is reported unreachable and the arm holds (PAUSED), s; 0: off."""
    unreachable_progress: float = 0.05
    """Relative EDE improvement that counts as progress for the unreachable check."""
    pause_on_recording_error: bool = True
    """A recording failure (event ``recording`` at level ``error``) pauses a running session:
    nothing goes unrecorded unless the operator resumes."""

    def __post_init__(self) -> None:
        for name in (
            "control_hz",
            "camera_hz",
            "tracking_timeout_s",
            "feedback_timeout_s",
            "feedback_fault_s",
            "camera_stall_fault_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"EngineConfig.{name} must be finite and > 0, got {value}")
        for name in ("max_point_jump_px", "unreachable_window_s", "max_frame_latency_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"EngineConfig.{name} must be finite and >= 0")
        if not 0.0 < self.unreachable_progress < 1.0:
            raise ValueError("EngineConfig.unreachable_progress must be in (0, 1)")
        if self.jump_confirm_frames < 1:
            raise ValueError("EngineConfig.jump_confirm_frames must be >= 1")
