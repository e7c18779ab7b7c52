"""Who may call what: one rule per route, checked for every request and websocket.

Each route declares its rule with its dependency (``user: Lead``, or
``dependencies=[PUBLIC]``; :class:`prepare.api.deps.AccessRule`); :func:`rules` reads them off the
app's routes. A route without one is refused (fail closed) and fails the authorization
test, so a new route cannot slip in unguarded. Identity comes from an API token
(``Authorization: Bearer pp_...``) or a browser session cookie; cookie sessions must send
their CSRF token in ``X-CSRF-Token`` on every state-changing request.
"""

from __future__ import annotations

from fastapi import WebSocketException
from fastapi.routing import APIRoute, APIWebSocketRoute
from starlette.requests import HTTPConnection

from prepare import auth
from prepare.api.deps import AccessRule, DbDep
from prepare.errors import Forbidden, Unauthorized
from prepare.roles import RANK

SESSION_COOKIE, CSRF_COOKIE, CSRF_HEADER = "prepare_session", "prepare_csrf", "x-csrf-token"
WRITES = {"POST", "PUT", "PATCH", "DELETE"}


def api_routes(app) -> list:
    """Every APIRoute and APIWebSocketRoute of the app, inside included routers too
    (FastAPI keeps an included router whole, as one route of the app)."""
    out: list = []

    def walk(items):
        for r in items:
            if isinstance(r, APIRoute | APIWebSocketRoute):
                out.append(r)
            elif hasattr(r, "original_router"):
                walk(r.original_router.routes)

    walk(app.routes)
    return out


def rules(app) -> dict[tuple[str, str], str]:
    """Each (method, path) of the app and the rule its route declares (a route without one
    is left out: :func:`authorize` refuses it). Two rules on one route is a bug, said here."""
    out: dict[tuple[str, str], str] = {}
    for r in api_routes(app):
        found = _declared(r.dependant)
        if len(found) > 1:
            raise ValueError(f"{r.path} declares the access rules {sorted(found)}; one only")
        methods = sorted((r.methods or set()) - {"HEAD"}) if isinstance(r, APIRoute) else ["WS"]
        out.update({(m, r.path): rule for m in methods for rule in found})
    return out


def with_roles(spec: dict, table: dict[tuple[str, str], str]) -> dict:
    """Say in an OpenAPI ``spec`` who may call each operation: ``x-role`` (the least role,
    or ``public``) and the same in words at the end of its description."""
    for path, ops in spec.get("paths", {}).items():
        for method, op in ops.items():
            rule = table.get((method.upper(), path))
            if rule is None or not isinstance(op, dict) or "x-role" in op:
                continue
            op["x-role"] = rule
            who = "Anyone may call it." if rule == "public" else f"Needs the {rule} role or higher."
            op["description"] = f"{op.get('description', '')}\n\n{who}".strip()
    return spec


def _declared(dependant) -> set[str]:
    found = set()
    for dep in dependant.dependencies:
        if isinstance(dep.call, AccessRule):
            found.add(dep.call.rule)
        found |= _declared(dep)
    return found


def routes(app) -> list[tuple[str, str]]:
    """Every (method, path) the app serves, websockets as method "WS"."""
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
        raise WebSocketException(code=1008, reason=exc.message[:120]) from None


def _authorize(conn: HTTPConnection, db) -> None:
    route = conn.scope.get("route")
    method = "WS" if conn.scope["type"] == "websocket" else conn.scope["method"]
    path = getattr(route, "path", "")
    table = getattr(conn.app.state, "rules", None)
    if table is None:  # read off the routes once, at the first request
        table = conn.app.state.rules = rules(conn.app)
    rule = table.get((method, path))
    if rule is None:
        raise Forbidden(f"{method} {path} has no access rule: refused")
    if rule == "public":
        return
    user, csrf = identify(conn, db)
    if user is None:
        raise Unauthorized("log in first (a session cookie or an API token)")
    if csrf is not None and method in WRITES and conn.headers.get(CSRF_HEADER) != csrf:
        raise Forbidden("missing or wrong X-CSRF-Token header for this session")
    if user["must_change"] and not path.startswith("/api/auth/"):
        raise Forbidden("change your one-time password first (POST /api/auth/password)")
    if RANK[user["role"]] < RANK[rule]:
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
