"""A bound on every request body, at the ASGI layer, before anything parses it.

A 300 MB JSON password once took 13 s and 840 MB of the server to refuse with a 422: the
body was read whole and parsed before any check. Here every HTTP request's body is counted
as it arrives, whatever its Content-Type and chunked or not, and one past
``PREPARE_MAX_JSON_BYTES`` gets a 413 in the one error shape; a declared Content-Length past
it is refused before a byte is read. The routes that stream a large body to a limit of their
own (the log upload, the label import) are left to it.
"""

from __future__ import annotations

from prepare.api.errors import error_response

STREAMED = frozenset({("POST", "/api/runs"), ("POST", "/api/labels/import")})


class BodyLimit:
    """ASGI middleware: a request body of at most ``limit`` bytes reaches the app, whole."""

    def __init__(self, app, limit: int, streamed: frozenset[tuple[str, str]] = STREAMED):
        self.app, self.limit, self.streamed = app, limit, streamed

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or (scope["method"], scope["path"]) in self.streamed:
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.limit):
            return await self._refuse(scope, receive, send, declared.decode("latin-1"))
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return  # the client left: nothing to answer
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > self.limit:
                return await self._refuse(scope, receive, send, f"more than {size}")
            if not message.get("more_body"):
                break
        await self.app(scope, _replay(b"".join(chunks), receive), send)

    async def _refuse(self, scope, receive, send, got: str) -> None:
        response = error_response(
            413,
            "body_too_large",
            f"the request body is {got} bytes; at most {self.limit} are read "
            "(PREPARE_MAX_JSON_BYTES; a log goes to the upload, labels to the label import)",
            {"max_bytes": self.limit},
        )
        response.headers["Connection"] = "close"  # the rest of the body is not read
        await response(scope, receive, send)


def _replay(body: bytes, receive):
    """A receive that gives the app the buffered body once, then the client's next message
    (a disconnect)."""
    given = False

    async def replay():
        nonlocal given
        if given:
            return await receive()
        given = True
        return {"type": "http.request", "body": body, "more_body": False}

    return replay
