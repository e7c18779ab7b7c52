"""One JSON error shape for every failure: ``{"error": {"code", "message", "detail"}}``."""

from __future__ import annotations

import logging
import sqlite3

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from starlette.exceptions import HTTPException as StarletteHTTPException

from prepare._damage import WHAT_TO_DO, report_damage
from prepare.api.access import api_routes
from prepare.errors import DatabaseDamaged, PrepareError

log = logging.getLogger("prepare.api")


def error_response(
    status: int, code: str, message: str, detail: dict | None = None
) -> JSONResponse:
    return JSONResponse(
        {"error": {"code": code, "message": message, "detail": detail or {}}}, status_code=status
    )


def _allowed(request: Request) -> list[str]:
    """The methods the API routes of this path answer. A method no API route has falls
    through to the static files under them, whose 405 would name theirs (GET, HEAD)."""

    path = request.url.path
    hits = [
        r for r in api_routes(request.app) if isinstance(r, APIRoute) and r.path_regex.match(path)
    ]
    exact = [r for r in hits if r.path == path]  # /models/rollback, not /models/{version}
    return sorted({m for r in exact or hits for m in r.methods or ()})


def install(app: FastAPI) -> None:
    """Every error the app can meet answered in the one JSON shape."""
    handlers = {
        PrepareError: _prepare,
        RequestValidationError: _validation,
        OverflowError: _overflow,
        sqlite3.DatabaseError: _database,
        StarletteHTTPException: _http,
        Exception: _internal,
    }
    for kind, handler in handlers.items():
        # Starlette types a handler by the base Exception; each of these takes its own kind
        app.add_exception_handler(kind, handler)  # type: ignore[arg-type]


async def _prepare(_request: Request, exc: PrepareError) -> JSONResponse:
    response = error_response(exc.http_status, exc.code, exc.message, exc.detail)
    if "retry_after" in exc.detail:
        response.headers["Retry-After"] = str(exc.detail["retry_after"])
    return response


async def _validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = exc.errors()
    first = errors[0] if errors else {}
    where = ".".join(str(p) for p in first.get("loc", ()))
    message = f"{where}: {first.get('msg', 'invalid request')}" if where else "invalid request"
    got = first.get("input")
    if where and isinstance(got, str | int | float) and not isinstance(got, bool):
        message += f" (got {repr(got)[:80]})"  # the bad value, as every error names it
    safe = [{"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg"))} for e in errors]
    return error_response(422, "invalid_request", message, {"errors": safe})


async def _overflow(_request: Request, exc: OverflowError) -> JSONResponse:
    # an id or time past SQLite's 64-bit integers reaches the database as an overflow
    return error_response(422, "invalid_request", f"a number is out of range: {exc}")


async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    code = {404: "not_found", 405: "method_not_allowed"}.get(exc.status_code, "http_error")
    response = error_response(exc.status_code, code, str(exc.detail))
    # Starlette's own headers (a 405's Allow, which RFC 9110 requires) stay
    response.headers.update(exc.headers or {})
    if exc.status_code in (404, 405):
        allowed = _allowed(request)
        if allowed and request.method not in allowed:
            # an API path asked with a method it has not: 405 naming those it has (a
            # method no API route has falls through to the static files, which say 404)
            response = error_response(405, "method_not_allowed", "Method Not Allowed")
            response.headers["Allow"] = ", ".join(allowed)
    return response


async def _database(request: Request, exc: sqlite3.DatabaseError) -> JSONResponse:
    """A damaged page of annotations.db (SQLite's plain DatabaseError: "malformed", "not a
    database") is a 503 that says what to do, and is recorded for health and the pages; a
    busy or locked database (OperationalError) a 503 to retry; the rest are bugs."""
    if type(exc) is sqlite3.DatabaseError:
        settings = request.app.state.settings
        report_damage(None, settings, str(exc), by=f"{request.method} {request.url.path}")
        return error_response(
            503, DatabaseDamaged.code, f"the database is damaged ({exc}): {WHAT_TO_DO}"
        )
    if isinstance(exc, sqlite3.OperationalError):
        response = error_response(
            503, "unavailable", f"the database is busy ({exc}); try again in a moment"
        )
        response.headers["Retry-After"] = "5"
        return response
    return await _internal(request, exc)


async def _internal(_request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error")
    return error_response(
        500, "internal_error", f"{type(exc).__name__}: the server failed; see its log"
    )
