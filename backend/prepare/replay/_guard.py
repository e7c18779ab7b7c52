"""A replay session's viser port answers the app's relay only.

viser serves its page and websocket on a loopback port with no check of its own (any Host,
any Origin, no log-in). A page in the user's browser can reach loopback ports (DNS
rebinding), so that port must refuse whatever does not come through the relay, which has
checked the session, the Host and the Origin. Each session gets a secret; the relay sends it
in :data:`RELAY_HEADER` on every request and websocket handshake, and the port refuses any
request without it (403) before viser sees it.

viser 1.x takes no request hook, and viser can bind Unix sockets no more than its client
can reach them, so the hook goes where viser opens its server: ``websockets``' ``serve``
is wrapped once, and acts only on the ports registered here (every other caller is left
alone). The session checks that viser bound the port it was given, so the guard cannot be
bypassed by viser moving to the next free port.
"""

from __future__ import annotations

import hmac
import http
import secrets
import threading

import websockets.asyncio.server as _ws_server

RELAY_HEADER = "x-prepare-relay"
_SECRETS: dict[int, str] = {}
_LOCK = threading.Lock()
_REAL_SERVE = _ws_server.serve


def _guarded_serve(handler, host=None, port=None, *args, process_request=None, **kw):
    secret = _SECRETS.get(port) if isinstance(port, int) else None
    if secret is None:
        return _REAL_SERVE(handler, host, port, *args, process_request=process_request, **kw)

    def check(connection, request):
        if not hmac.compare_digest(request.headers.get(RELAY_HEADER, ""), secret):
            return connection.respond(
                http.HTTPStatus.FORBIDDEN, "this port answers the PrePARE app's relay only\n"
            )
        return process_request(connection, request) if process_request else None

    return _REAL_SERVE(handler, host, port, *args, process_request=check, **kw)


def guard(port: int) -> str:
    """Register ``port`` (before viser binds it); the secret the relay must send."""
    with _LOCK:
        # viser looks serve up at each call; a function where websockets has a class
        _ws_server.serve = _guarded_serve  # type: ignore[misc,assignment]
        secret = _SECRETS[port] = secrets.token_urlsafe(24)
    return secret


def release(port: int) -> None:
    with _LOCK:
        _SECRETS.pop(port, None)
