"""Request bodies are bounded before they are parsed (issue 43 item 3)."""

from __future__ import annotations

import asyncio
import re
from concurrent.futures import ThreadPoolExecutor

from fastapi.routing import APIRoute

from prepare.api._bodies import STREAMED, BodyLimit
from prepare.api.access import api_routes

MB = 1024**2


def test_a_log_in_of_one_mb_and_one_byte_gets_a_413_in_the_one_error_shape(settings, client):
    body = b'{"username": "lead", "password": "' + b"x" * MB + b'"}'
    r = client.post("/api/auth/login", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    err = r.json()["error"]
    assert err["code"] == "body_too_large" and err["detail"] == {"max_bytes": MB}
    assert "PREPARE_MAX_JSON_BYTES" in err["message"] and str(len(body)) in err["message"]


def test_a_body_just_within_the_bound_reaches_the_route(client):
    pad = b" " * (MB - 100)  # JSON allows the whitespace: a valid body of nearly 1 MB
    r = client.post(
        "/api/auth/login",
        content=b'{"username": "nobody", "password": "wrong"}' + pad,
        headers={"Content-Type": "application/json"},
    )
    assert r.status_code == 401, r.text


def test_every_route_with_a_body_refuses_one_past_the_bound_whatever_its_type(client):
    refused, tried = [], 0
    for route in api_routes(client.app):
        if not isinstance(route, APIRoute):
            continue
        for method in sorted(route.methods & {"POST", "PUT", "PATCH", "DELETE"}):
            if (method, route.path) in STREAMED:
                continue
            path = re.sub(r"\{[^}]+\}", "1", route.path)
            for kind in ("application/json", "text/plain", "application/octet-stream"):
                r = client.request(
                    method, path, content=b"0" * (MB + 1), headers={"Content-Type": kind}
                )
                tried += 1
                if r.status_code != 413:
                    refused.append((method, path, kind, r.status_code))
    assert refused == [] and tried >= 60, tried  # 20-odd routes with a body, three types each


def _run(limit: int, chunks: list[bytes], declared: int | None = None):
    """BodyLimit over an app that echoes the body's length, fed ``chunks`` as a chunked
    upload (more_body on all but the last); the status and the app's view of the body."""
    seen, sent, given = [], [], list(chunks)

    async def app(scope, receive, send):
        message = await receive()
        seen.append(len(message["body"]))
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b""})

    async def receive():
        body = given.pop(0)
        return {"type": "http.request", "body": body, "more_body": bool(given)}

    async def send(message):
        sent.append(message)

    headers = [] if declared is None else [(b"content-length", str(declared).encode())]
    scope = {"type": "http", "method": "POST", "path": "/api/auth/login", "headers": headers}
    # a thread of its own: in the full run the browser tests' Playwright holds this
    # thread's event loop, and asyncio.run refuses to nest
    with ThreadPoolExecutor(1) as pool:
        pool.submit(asyncio.run, BodyLimit(app, limit)(scope, receive, send)).result()
    return sent[0]["status"], seen, len(given)


def test_a_chunked_body_is_refused_at_the_chunk_that_passes_the_bound():
    status, seen, left = _run(10, [b"12345", b"67890", b"1", b"never read"])
    assert status == 413 and seen == [] and left == 1  # the app saw nothing


def test_a_chunked_body_within_the_bound_reaches_the_app_whole():
    assert _run(10, [b"12345", b"67890"]) == (200, [10], 0)


def test_a_declared_length_past_the_bound_is_refused_before_a_byte_is_read():
    assert _run(10, [b"x" * 11], declared=11) == (413, [], 1)
