"""Relay a replay session's viser server (HTTP and its websocket) through the app.

viser binds loopback; the browser reaches it at ``/api/replay/sessions/ID/view/`` on the
app's own origin, so the app's session, Host check and Origin check cover it, and a
browser on the LAN or behind a proxy needs no second port. viser's client derives its
websocket address from its page's address (``.../view/`` -> ``ws(s)://.../view``).
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import Response, WebSocket, WebSocketDisconnect
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, WebSocketException

from prepare.errors import BadRequest, Unavailable
from prepare.replay import RELAY_HEADER

# viser's client is one HTML file of inline module scripts that start web workers from blob
# URLs: its page may run its own inline code, and connect to this origin only.
VIEWER_CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' blob:; "
    "worker-src 'self' blob:; img-src 'self' data: blob:; style-src 'self' "
    "'unsafe-inline'; font-src 'self' data:; connect-src 'self' data: blob:; "
    "object-src 'none'; base-uri 'none'; frame-ancestors 'self'"
)


async def fetch(port: int, secret: str, path: str, query: str) -> Response:
    # here, not at the top: keeps httpx out of start-up
    import httpx

    if any(ord(c) < 0x20 or c in "\\" for c in path + query):
        raise BadRequest(
            f"the viewer path {path[:80]!r} holds a control character or a backslash; "
            "expected a plain path"
        )
    url = f"http://127.0.0.1:{port}/{path}" + (f"?{query}" if query else "")
    try:
        async with httpx.AsyncClient(timeout=30) as client:
            r = await client.get(url, headers={RELAY_HEADER: secret})
    except httpx.InvalidURL as exc:
        raise BadRequest(f"the viewer path is not a valid URL: {exc}") from None
    except httpx.HTTPError as exc:
        raise Unavailable(
            f"the replay's viser server does not answer ({exc}); open the replay again"
        ) from None
    keep = {
        k: v
        for k, v in r.headers.items()
        if k.lower() in ("content-type", "cache-control", "etag", "last-modified")
    }
    return Response(
        r.content, status_code=r.status_code, headers=keep | {"content-security-policy": VIEWER_CSP}
    )


async def relay(websocket: WebSocket, port: int, secret: str) -> None:

    asked = list(websocket.scope.get("subprotocols") or [])
    try:
        upstream = await connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=asked or None,
            max_size=None,
            compression=None,
            additional_headers={RELAY_HEADER: secret},
        )
    except (OSError, WebSocketException):
        await websocket.close(code=1011, reason="the replay's viser server does not answer")
        return
    await websocket.accept(subprotocol=upstream.subprotocol)

    async def down() -> None:  # viser -> browser
        async for msg in upstream:
            if isinstance(msg, bytes):
                await websocket.send_bytes(msg)
            else:
                await websocket.send_text(msg)

    async def up() -> None:  # browser -> viser
        while True:
            msg = await websocket.receive()
            if msg["type"] == "websocket.disconnect":
                return
            await upstream.send(
                msg["bytes"] if msg.get("bytes") is not None else msg.get("text", "")
            )

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, ConnectionClosed, RuntimeError
            ):
                await t
        await upstream.close()
        # The browser may be gone already; closing a closed socket is not an error here.
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await websocket.close()
