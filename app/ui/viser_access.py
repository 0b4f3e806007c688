"""The console's :class:`~app.backend.access.AccessPolicy` on viser's own server.

viser 1.1.1 serves its page and its websocket from one ``websockets`` server and offers no
hook for either; it builds that server with ``websockets.asyncio.server.serve(...,
process_request=...)`` in a thread that :class:`viser.ViserServer` waits for. While the
console constructs its ``ViserServer``, :func:`guarded_viser` wraps that ``serve`` so that
every HTTP request and websocket handshake first passes the policy: a wrong Host or
Origin gets 403, no token 401; the first page load with ``?token=`` sets the cookie that
the page's assets and its websocket then carry. (Checked by tests against the real
server: if a viser upgrade moves the call, they fail.)
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

from app.backend.access import AccessPolicy

_patch_lock = threading.Lock()


def _guard(policy: AccessPolicy, inner: Any) -> Any:
    """A ``process_request`` that applies ``policy`` before viser's own (``inner``)."""

    def process_request(connection: Any, request: Any) -> Any:
        headers = {k.lower(): v for k, v in request.headers.raw_items()}
        path, _, query = request.path.partition("?")
        websocket = headers.get("upgrade", "").lower() == "websocket"
        verdict = policy.check("GET", headers, query, websocket=websocket)
        if verdict.status:
            return connection.respond(verdict.status, verdict.reason + "\n")
        response = inner(connection, request) if inner is not None else None
        if response is not None and verdict.set_cookie and response.status_code == 200:
            response.headers["Set-Cookie"] = policy.set_cookie_header()
        return response

    return process_request


@contextlib.contextmanager
def guarded_viser(policy: AccessPolicy | None) -> Iterator[None]:
    """Within this block, a ``websockets`` server created by viser enforces ``policy``
    (None: nothing changes). Construct the ``ViserServer`` inside it."""
    if policy is None:
        yield
        return
    import websockets.asyncio.server as ws_server

    with _patch_lock:
        original = ws_server.serve

        def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
            return original(
                handler, *args, process_request=_guard(policy, process_request), **kwargs
            )

        ws_server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]
