"""The session engine: one control loop over an arm and a feature source, driven by commands.

Public API: :class:`SessionEngine`, its :class:`EngineConfig`, the commands
(:mod:`app.backend.engine.commands`) and what it publishes
(:mod:`app.backend.engine.telemetry`).
"""

from app.backend.engine.config import EngineConfig as EngineConfig
from app.backend.engine.core import CommandResult as CommandResult
from app.backend.engine.core import SessionEngine as SessionEngine
