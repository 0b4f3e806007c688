"""Live monitoring in Rerun: step logger, default blueprint, live viewer server.

The logger process of :mod:`app.backend.recording` drives these; ``ddpmi replay --mode view``
reuses :class:`~app.backend.rerun_log.step_logger.StepLogger` on recorded steps.
"""
