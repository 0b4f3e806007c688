"""Who may talk to the console's servers: a secret token, the Origin and the Host header.

Modelled on the Jupyter server. Each console draws a random token at start and prints it in
the GUI's URL (``http://127.0.0.1:8080/?token=…``). A request carries it as a header
(``Authorization: token …`` or ``Bearer …``, or ``X-DDPMI-Token``), as a ``token`` query
parameter (the first visit), or in the cookie that a first visit with the token sets
(``HttpOnly``, ``SameSite=Strict``: a browser never sends it with a request from another
site). On top of the token, whether or not one is required (``--no-auth``):

* the ``Host`` header must name this machine as the console was bound (127.0.0.1,
  localhost, [::1], the ``--host`` value): a page on ``evil.example`` whose name was
  rebound to 127.0.0.1 is refused (DNS rebinding);
* a request that changes state (every method but GET/HEAD/OPTIONS) and every websocket
  handshake with an ``Origin`` must come from one of the console's own pages (its GUI or
  the API's ``/docs``, on one of the console's ports); a cross-site "simple" POST, which a
  browser sends without asking, is refused before it reaches the engine.

Programs that are not browsers (``curl``, scripts, the tests) send no ``Origin``: they
need the token only. :class:`AccessPolicy` decides; :mod:`app.backend.api.server` (ASGI
middleware) and :mod:`app.ui.console` (viser's websocket server) enforce it.
"""

from __future__ import annotations

import hashlib
import hmac
import http.cookies
import secrets
import socket
import threading
import urllib.parse
from collections.abc import Iterable, Mapping
from typing import NamedTuple

#: Methods that only read.
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: Names by which a loopback-bound console is reached.
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
#: Header carrying the token (besides ``Authorization``).
TOKEN_HEADER = "x-ddpmi-token"


class Verdict(NamedTuple):
    """Why a request is refused (``status`` 0: allowed)."""

    status: int
    """HTTP status: 0 allowed, 401 no valid token, 403 foreign Origin or Host."""
    reason: str
    """What is wrong, for the response body (empty when allowed)."""
    set_cookie: bool = False
    """True when the request brought the token in its query: answer with the cookie."""


ALLOWED = Verdict(0, "")


def host_names(bound: str) -> frozenset[str]:
    """The names the ``Host`` header may carry for a server bound to ``bound``.

    Loopback names always; ``bound`` itself; for a wildcard bind (0.0.0.0, ::) also this
    machine's host name, its fully qualified name and their addresses.
    """
    names = set(LOOPBACK_HOSTS) | {bound.strip("[]").lower()}
    if bound in ("0.0.0.0", "::", ""):
        for name in {socket.gethostname(), socket.getfqdn()}:
            names.add(name.lower())
            try:
                names.update(socket.gethostbyname_ex(name)[2])
            except OSError:
                pass
    return frozenset(n for n in names if n)


def _split_host(value: str) -> tuple[str, int | None]:
    """``"[::1]:8000"`` -> ``("::1", 8000)``; ``"localhost"`` -> ``("localhost", None)``."""
    value = value.strip().lower()
    if value.startswith("["):
        name, _, rest = value[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    elif value.count(":") == 1:
        name, _, port = value.partition(":")
    else:
        name, port = value, ""
    return name, int(port) if port.isdigit() else None


class AccessPolicy:
    """Token, Host and Origin rules of one console (thread-safe; ports are added as the
    servers bind them).

    Args:
        token: the secret every request must carry; None: no token (``--no-auth``).
        bound_host: the host the servers were bound to (``--host``).
        ports: the console's own ports (GUI, API); more with :meth:`add_port`.
    """

    def __init__(
        self, token: str | None, bound_host: str = "127.0.0.1", ports: Iterable[int] = ()
    ) -> None:
        self.token = token
        self.hosts = host_names(bound_host)
        self._ports: set[int] = set(ports)
        self._lock = threading.Lock()
        digest = hashlib.sha256((token or "").encode()).hexdigest()[:10]
        self.cookie_name = f"ddpmi-token-{digest}"
        """Per-token cookie name: two consoles on one machine do not overwrite each other."""

    @classmethod
    def generate(cls, bound_host: str = "127.0.0.1", *, auth: bool = True) -> AccessPolicy:
        """A policy with a fresh random token (``auth=False``: no token, checks stay)."""
        return cls(secrets.token_urlsafe(32) if auth else None, bound_host)

    def add_port(self, port: int) -> None:
        """Allow pages served on ``port`` (a server of this console bound it)."""
        with self._lock:
            self._ports.add(int(port))

    @property
    def ports(self) -> frozenset[int]:
        """The console's own ports."""
        with self._lock:
            return frozenset(self._ports)

    # ------------------------------------------------------------------ the rules
    def host_ok(self, host: str | None) -> bool:
        """The ``Host`` header names this machine (an absent one is HTTP/1.0: allowed)."""
        if host is None:
            return True
        return _split_host(host)[0] in self.hosts

    def origin_ok(self, origin: str | None) -> bool:
        """The ``Origin`` is one of the console's own pages (absent: not a browser page)."""
        if origin is None:
            return True
        parts = urllib.parse.urlsplit(origin.strip())
        if parts.scheme not in ("http", "https") or not parts.hostname:
            return False  # includes "null" (sandboxed frames, file:// pages)
        port = parts.port or (443 if parts.scheme == "https" else 80)
        return parts.hostname.lower() in self.hosts and port in self.ports

    def token_in(self, headers: Mapping[str, str], query: str) -> tuple[bool, bool]:
        """(a valid token was presented, it came in the query string)."""
        if self.token is None:
            return True, False
        auth = headers.get("authorization", "")
        scheme, _, value = auth.partition(" ")
        candidates = [headers.get(TOKEN_HEADER, "")]
        if scheme.lower() in ("token", "bearer"):
            candidates.append(value.strip())
        jar = http.cookies.SimpleCookie()
        try:
            jar.load(headers.get("cookie", ""))
        except http.cookies.CookieError:
            pass
        if self.cookie_name in jar:
            candidates.append(jar[self.cookie_name].value)
        if any(c and hmac.compare_digest(c, self.token) for c in candidates):
            return True, False
        for value in urllib.parse.parse_qs(query).get("token", []):
            if hmac.compare_digest(value, self.token):
                return True, True
        return False, False

    def check(
        self, method: str, headers: Mapping[str, str], query: str = "", *, websocket: bool = False
    ) -> Verdict:
        """Judge one request; ``headers`` with lower-case names."""
        if not self.host_ok(headers.get("host")):
            return Verdict(403, f"Host {headers.get('host')!r} is not this console")
        changes = websocket or method.upper() not in SAFE_METHODS
        if changes and not self.origin_ok(headers.get("origin")):
            return Verdict(403, f"Origin {headers.get('origin')!r} may not use this console")
        if changes and headers.get("sec-fetch-site") == "cross-site":
            return Verdict(403, "a cross-site request may not use this console")
        ok, from_query = self.token_in(headers, query)
        if not ok:
            return Verdict(
                401,
                "a token is required: open the URL the console printed "
                "(…?token=…) or send 'Authorization: token …'",
            )
        return Verdict(0, "", from_query)

    def set_cookie_header(self) -> str:
        """The ``Set-Cookie`` value that lets a browser carry the token from now on."""
        return f"{self.cookie_name}={self.token}; Path=/; HttpOnly; SameSite=Strict"

    def url(self, base: str, path: str = "/") -> str:
        """``base + path`` with the token in the query (as printed for the operator)."""
        url = base.rstrip("/") + path
        return url if self.token is None else f"{url}?token={self.token}"


def warn_no_auth() -> None:
    """Say on stderr (and in the log) that the console runs without its token."""
    import logging
    import sys

    msg = (
        "WARNING: --no-auth: the GUI and the API accept requests without a token; any "
        "program on this machine (and any page passing the Origin check) can move the robot"
    )
    print(msg, file=sys.stderr)
    logging.getLogger(__name__).warning(msg)


class AccessMiddleware:
    """ASGI middleware enforcing an :class:`AccessPolicy` on HTTP and websocket requests.

    A refused HTTP request gets ``status`` and a JSON ``detail``; a refused websocket
    handshake is closed before it is accepted (HTTP 403). A valid ``?token=`` answers with
    the cookie.
    """

    def __init__(self, app, policy: AccessPolicy) -> None:  # noqa: ANN001 - any ASGI app
        self.app, self.policy = app, policy

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 - ASGI
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        query = scope.get("query_string", b"").decode("latin-1")
        websocket = scope["type"] == "websocket"
        verdict = self.policy.check(scope.get("method", "GET"), headers, query, websocket=websocket)
        if verdict.status:
            if websocket:
                await send({"type": "websocket.close", "code": 1008, "reason": verdict.reason})
                return
            import json

            body = json.dumps({"detail": verdict.reason}).encode()
            extra = [(b"www-authenticate", b"token")] if verdict.status == 401 else []
            await send(
                {
                    "type": "http.response.start",
                    "status": verdict.status,
                    "headers": [
                        (b"content-type", b"application/json"),
                        (b"content-length", str(len(body)).encode()),
                        *extra,
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
            return
        if not verdict.set_cookie or websocket:
            await self.app(scope, receive, send)
            return
        cookie = self.policy.set_cookie_header().encode("latin-1")

        async def send_with_cookie(message) -> None:  # noqa: ANN001
            if message["type"] == "http.response.start":
                message = {
                    **message,
                    "headers": [*message.get("headers", []), (b"set-cookie", cookie)],
                }
            await send(message)

        await self.app(scope, receive, send_with_cookie)
