"""Who may call what: one rule per route, checked for every request and websocket.

A route missing from :data:`RULES` is refused (fail closed) and fails the authorization
test, so a new route cannot slip in unguarded. Identity comes from an API token
(``Authorization: Bearer pp_...``) or a browser session cookie; cookie sessions must send
their CSRF token in ``X-CSRF-Token`` on every state-changing request.
"""

from __future__ import annotations

from starlette.requests import HTTPConnection

from prepare import auth
from prepare.api.deps import DbDep
from prepare.errors import Forbidden, Unauthorized

SESSION_COOKIE, CSRF_COOKIE, CSRF_HEADER = "prepare_session", "prepare_csrf", "x-csrf-token"
WRITES = {"POST", "PUT", "PATCH", "DELETE"}

_A, _L, _ADM, _P = "annotator", "lead", "admin", "public"
RULES: dict[tuple[str, str], str] = {
    ("GET", "/api/health"): _P,
    ("POST", "/api/auth/login"): _P,
    ("POST", "/api/auth/demo"): _P,
    ("GET", "/api/auth/me"): _P,
    ("POST", "/api/auth/logout"): _A,
    ("POST", "/api/auth/password"): _A,
    ("GET", "/api/auth/tokens"): _A,
    ("POST", "/api/auth/tokens"): _A,
    ("DELETE", "/api/auth/tokens/{token_id}"): _A,
    ("GET", "/api/users"): _ADM,
    ("POST", "/api/users"): _ADM,
    ("PATCH", "/api/users/{user_id}"): _ADM,
    ("GET", "/api/audit"): _ADM,
    ("POST", "/api/runs"): _L,
    ("GET", "/api/runs"): _A,
    ("GET", "/api/runs/{run_id}"): _A,
    ("GET", "/api/runs/{run_id}/signals"): _A,
    ("GET", "/api/runs/{run_id}/traces"): _A,
    ("GET", "/api/runs/{run_id}/foot-cues"): _A,
    ("GET", "/runs/{run_id}"): _P,  # the page of a deep link; its data needs a log-in
    ("GET", "/docs"): _P,  # Swagger UI's page; the schema is public too
    ("GET", "/api/jobs"): _A,
    ("GET", "/api/jobs/{job_id}"): _A,
    ("POST", "/api/jobs/{job_id}/cancel"): _L,
    ("GET", "/api/detectors"): _A,
    ("POST", "/api/runs/{run_id}/detect"): _L,
    ("GET", "/api/runs/{run_id}/detection"): _A,
    ("POST", "/api/queue/next"): _A,
    ("POST", "/api/items/{item_id}/release"): _A,
    ("POST", "/api/labels"): _A,
    ("GET", "/api/labels"): _A,
    ("POST", "/api/labels/{event_id}/undo"): _A,
    ("GET", "/api/adjudication"): _L,
    ("POST", "/api/adjudication/{item_id}"): _L,
    ("POST", "/api/labels/import"): _L,
    ("GET", "/api/labels/export"): _L,
    ("GET", "/api/stats"): _A,
    ("GET", "/api/worklist"): _L,  # the counts show verdicts in aggregate: leads only
    ("POST", "/api/replay/sessions"): _A,
    ("GET", "/api/replay/sessions/{session_id}"): _A,
    ("DELETE", "/api/replay/sessions/{session_id}"): _A,
    ("POST", "/api/replay/sessions/{session_id}/item"): _A,
    ("POST", "/api/replay/sessions/{session_id}/cursor"): _A,
    ("WS", "/api/replay/sessions/{session_id}/cursor"): _A,
    ("GET", "/api/replay/sessions/{session_id}/view/{path:path}"): _A,
    ("WS", "/api/replay/sessions/{session_id}/view"): _A,
    ("POST", "/api/train"): _L,
    ("POST", "/api/experiments"): _L,
    ("GET", "/api/experiments"): _L,
    ("GET", "/api/experiments/{experiment_id}/plot.svg"): _L,
    ("GET", "/api/models"): _A,
    ("GET", "/api/models/{version}"): _L,
    ("POST", "/api/models/{version}/promote"): _L,
    ("POST", "/api/models/rollback"): _L,
    ("GET", "/api/models/{version}/download/{fmt}"): _L,
    ("POST", "/api/runs/{run_id}/deployment"): _L,
    ("GET", "/api/runs/{run_id}/deployment"): _A,
    ("GET", "/api/runs/{run_id}/deployments"): _A,
    ("GET", "/api/runs/{run_id}/deployment.svg"): _A,
    ("GET", "/api/runs/{run_id}/risk-map"): _L,
    ("GET", "/api/sites/{site}/risk-map"): _L,
    ("WS", "/api/predict/stream"): _L,
}


def api_routes(app) -> list:
    """Every APIRoute and APIWebSocketRoute of the app, inside included routers too
    (FastAPI keeps an included router whole, as one route of the app)."""
    from fastapi.routing import APIRoute, APIWebSocketRoute

    out: list = []

    def walk(items):
        for r in items:
            if isinstance(r, APIRoute | APIWebSocketRoute):
                out.append(r)
            elif hasattr(r, "original_router"):
                walk(r.original_router.routes)

    walk(app.routes)
    return out


def routes(app) -> list[tuple[str, str]]:
    """Every (method, path) the app serves, websockets as method "WS"."""
    from fastapi.routing import APIRoute

    out: list[tuple[str, str]] = []
    for r in api_routes(app):
        if isinstance(r, APIRoute):
            out.extend((m, r.path) for m in sorted((r.methods or set()) - {"HEAD"}))
        else:
            out.append(("WS", r.path))
    return out


def identify(conn: HTTPConnection, db) -> tuple[auth.User | None, str | None]:
    """(user, the session's CSRF token or None for a bearer token)."""
    header = conn.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        user = auth.token_user(db, header[7:].strip())
        if user is None:
            raise Unauthorized("the API token is unknown or revoked")
        return user, None
    cookie = conn.cookies.get(SESSION_COOKIE)
    found = auth.session_user(db, cookie) if cookie else None
    return found if found else (None, None)


async def authorize(conn: HTTPConnection, db: DbDep) -> None:
    """The app-wide dependency: find the route's rule, the caller, and check both. A
    websocket refused is closed with 1008 (policy violation) and the reason. The database
    connection is the request's own (FastAPI caches the dependency), not a second one.
    On the event loop: two indexed lookups are cheaper than a hop to the thread pool."""
    try:
        _authorize(conn, db)
    except (Unauthorized, Forbidden) as exc:
        if conn.scope["type"] != "websocket":
            raise
        from fastapi import WebSocketException

        raise WebSocketException(code=1008, reason=exc.message[:120]) from None


def _authorize(conn: HTTPConnection, db) -> None:
    route = conn.scope.get("route")
    method = "WS" if conn.scope["type"] == "websocket" else conn.scope["method"]
    path = getattr(route, "path", "")
    rule = RULES.get((method, path))
    if rule is None:
        raise Forbidden(f"{method} {path} has no access rule: refused")
    if rule == _P:
        return
    user, csrf = identify(conn, db)
    if user is None:
        raise Unauthorized("log in first (a session cookie or an API token)")
    if csrf is not None and method in WRITES and conn.headers.get(CSRF_HEADER) != csrf:
        raise Forbidden("missing or wrong X-CSRF-Token header for this session")
    if user["must_change"] and not path.startswith("/api/auth/"):
        raise Forbidden("change your one-time password first (POST /api/auth/password)")
    if auth.RANK[user["role"]] < auth.RANK[rule]:
        raise Forbidden(
            f"{method} {path} needs the {rule} role; {user['username']} is {user['role']}"
        )
    _check_scope(user.get("token_scope"), method, path)
    conn.state.user = user


ANNOTATE_PATHS = ("/api/labels", "/api/queue/", "/api/items/", "/api/replay/")


def _check_scope(scope: str | None, method: str, path: str) -> None:
    """A read token only reads (GET, websockets); an annotate token also writes labels, the
    queue and replays; a full token (or a session) does what the role allows."""
    if scope in (None, "full") or method in ("GET", "WS"):
        return
    if (
        scope == "annotate"
        and path.startswith(ANNOTATE_PATHS)
        and not path.startswith(("/api/labels/import", "/api/labels/export"))
    ):
        return
    raise Forbidden(
        f"this API token's scope is {scope!r}: {method} {path} needs a wider one", scope=scope
    )


def acting_as(user: auth.User, annotator: str | None) -> str:
    """The annotator name a request acts for: an annotator always acts as themself; a lead
    or admin may name someone (imports, tools, tests of several annotators)."""
    if user["role"] == "annotator" or not annotator:
        return user["username"]
    return annotator
