"""Re-log a recording to Rerun on its original timeline (``ddpmi replay --mode view``).

Writes an ``.rrd`` (``save``) and/or serves the live viewer; the data is the recorded steps,
so the ``step`` and ``time`` timelines match the original session exactly.
"""

from __future__ import annotations

from pathlib import Path

from app.backend.recording.reader import Recording
from app.backend.recording.replay_records import step_records
from app.backend.rerun_log.config import RerunLogConfig
from app.backend.rerun_log.session_stream import close_session_stream, open_session_stream
from app.backend.rerun_log.step_logger import StepLogger


def relog(rec: Recording, cfg: RerunLogConfig, *, save: Path | None, live_uri: str | None) -> int:
    """Log every recorded step; returns the number of steps logged.

    Args:
        rec: the loaded recording.
        cfg: logger settings (camera encoding ...).
        save: write this ``.rrd`` file, or None.
        live_uri: also send to this live server (``rerun+http://…/proxy``), or None.
    """
    stream = open_session_stream(
        rec.meta, cfg, rrd_path=save, live_uri=live_uri, name=f"replay {rec.directory.name}"
    )
    logger = StepLogger(stream, rec.meta, cfg)
    n = 0
    try:
        for r in step_records(rec):
            logger.log_step(r, jpeg=r.frame.jpeg if r.frame is not None else None)
            n += 1
    finally:
        close_session_stream(stream, timeout_s=30.0)
    return n
