"""Live monitoring in Rerun: step logger, default blueprint, live viewer server.

The logger process of :mod:`app.backend.recording` drives these; ``ddpmi replay --mode view``
reuses :class:`~app.backend.rerun_log.step_logger.StepLogger` on recorded steps.
"""

import os

# Sessions stream to .rrd without a footer on purpose (see session_stream.py; the footer is
# written when the file is compacted at close), so rerun's warning about it on every session
# start is noise. Read by rerun's logger when rerun is first imported; a user's RUST_LOG wins.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
