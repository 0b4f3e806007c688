"""Network exposure: every server binds 127.0.0.1 unless told otherwise, and says so loudly."""

from __future__ import annotations

import ipaddress
import logging
import sys

log = logging.getLogger(__name__)

LOOPBACK_NAMES = ("localhost",)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def warn_if_public(what: str, host: str) -> bool:
    """Print a warning on stderr when ``host`` is not a loopback address; True if it warned."""
    if is_loopback(host):
        return False
    msg = (
        f"WARNING: the {what} binds {host}, reachable from other machines, with no "
        "authentication. Put it behind an authenticated reverse proxy or bind 127.0.0.1."
    )
    print(msg, file=sys.stderr)
    log.warning(msg)
    return True
