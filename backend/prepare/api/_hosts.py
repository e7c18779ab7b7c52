"""Which Host names the app answers to, checked before any route runs.

A browser sends the name it resolved in ``Host``; a page of another site that re-binds its
own name to 127.0.0.1 (DNS rebinding) reaches the port with its own name there, so an app
that answers every Host serves that page. The allow-list refuses it. Websockets are not
covered by the CSRF check or the same-origin policy, so a cookie-authenticated websocket
must also come from an allowed ``Origin``.
"""

from __future__ import annotations

import ipaddress
from urllib.parse import urlsplit

from prepare.api.errors import error_response
from prepare.errors import ConfigError
from prepare.settings import Settings

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")


def loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return host == "localhost"


def allowed_hosts(settings: Settings) -> frozenset[str]:
    """``PREPARE_ALLOWED_HOSTS`` as lowercase ``name`` or ``name:port`` entries; by default,
    on a loopback bind, the loopback names with the port. ``*`` allows any Host."""
    given = [h.strip().lower() for h in settings.allowed_hosts.split(",") if h.strip()]
    if given:
        return frozenset(given)
    if not loopback(settings.host):
        raise ConfigError(
            f"PREPARE_HOST={settings.host!r} is not a loopback address: set "
            "PREPARE_ALLOWED_HOSTS to the names browsers use for this app (e.g. "
            f"lab-host:{settings.port}), or '*' to answer any Host",
            key="PREPARE_ALLOWED_HOSTS",
        )
    return frozenset(f"{name}:{settings.port}" for name in LOOPBACK_NAMES)


def host_allowed(host: str, allowed: frozenset[str]) -> bool:
    host = host.strip().lower()
    if "*" in allowed or host in allowed:
        return True
    name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
    return name in allowed  # an entry without a port allows every port


class HostGuard:
    """ASGI middleware: 400 for a request whose Host is not allowed; a websocket is also
    closed when it carries a cookie and its Origin is missing or not allowed (a robot
    bridge with a Bearer token may send no Origin)."""

    def __init__(self, app, allowed: frozenset[str]) -> None:
        self.app, self.allowed = app, allowed

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {
            k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])
        }
        host = headers.get("host", "")
        if not host_allowed(host, self.allowed):
            return await _refuse(
                scope,
                receive,
                send,
                f"Host {host!r} is not one this app answers "
                "to; expected one of PREPARE_ALLOWED_HOSTS: " + ", ".join(sorted(self.allowed)),
                "bad_host",
            )
        if scope["type"] == "websocket" and "cookie" in headers:
            origin = headers.get("origin", "")
            if not origin or not host_allowed(urlsplit(origin).netloc, self.allowed):
                return await _refuse(
                    scope,
                    receive,
                    send,
                    f"Origin {origin!r} is not an allowed host "
                    "for a websocket with a session cookie",
                    "bad_origin",
                )
        return await self.app(scope, receive, send)


async def _refuse(scope, receive, send, message: str, code: str) -> None:
    if scope["type"] == "websocket":
        # closing before accepting makes the server answer the handshake with 403
        return await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
    await error_response(400, code, message)(scope, receive, send)  # the one error shape
