"""``ddpmi run``: one headless session; ``--json`` prints the result object on stdout.

Exit code 0 when the session ran (converged or not), 2 for bad arguments (with a message
on stderr). Progress and logs go to stderr, so stdout holds only the JSON object.
"""

from __future__ import annotations

import logging
import sys

from app.backend.cli import json_out
from app.backend.cli.args import parse
from app.backend.session.headless import RunConfig, RunError, run_session


def main(argv: list[str]) -> int:
    """Parse ``argv``, run the session, print the result."""
    cfg = parse(RunConfig, argv, "ddpmi run", __doc__)
    logging.basicConfig(
        level=logging.WARNING, stream=sys.stderr, format="%(levelname)s %(message)s"
    )
    try:
        result, _ = run_session(cfg)
    except RunError as exc:
        print(f"ddpmi run: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - e.g. a malformed scene file: say which, exit 2
        name = type(exc).__name__
        if name in ("SceneError", "JointMapError", "RosUnavailable", "FileNotFoundError"):
            print(f"ddpmi run: {exc}", file=sys.stderr)
            return 2
        raise
    if cfg.json:
        print(json_out.dumps(result))
    else:
        state = "converged" if result["converged"] else "did not converge"
        print(
            f"{result['robot']} in {result['scene']} ({result['method']}, seed {result['seed']}): "
            f"{state} in {result['steps']} steps, final EDE {result['final_ede_px']} px, "
            f"{result['wall_s']} s"
        )
    return 0
