"""Routes for logging in and out, passwords, API tokens, users (admins) and the audit log."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel, Field

from prepare import auth
from prepare.api._hosts import loopback
from prepare.api._throttle import DEVICE_COOKIE, DEVICE_S
from prepare.api.access import CSRF_COOKIE, SESSION_COOKIE, identify
from prepare.api.deps import ADMIN, ANNOTATOR, PUBLIC, Admin, Annotator, DbDep, SettingsDep
from prepare.api.schemas import (
    AuditLog,
    LoggedIn,
    LoggedOut,
    Me,
    NewToken,
    NewUser,
    OneUser,
    PasswordChanged,
    Revoked,
    Tokens,
    Users,
)
from prepare.auth import User
from prepare.errors import Forbidden, PrepareError, Unauthorized
from prepare.roles import Role, Scope

router = APIRouter(prefix="/api", tags=["auth"])


class LoginIn(BaseModel):
    username: str = Field(max_length=64)
    password: str = Field(max_length=256)


class PasswordIn(BaseModel):
    old: str = Field(max_length=256)
    new: str = Field(max_length=256)


class TokenIn(BaseModel):
    name: str = Field("token", max_length=64)
    scope: Scope = "full"
    expires_days: float | None = Field(
        None, gt=0, le=3650, strict=True, description="None: no expiry"
    )  # strict: `true` is no number of days


class UserIn(BaseModel):
    username: str = Field(pattern=f"^{auth.USERNAME_PATTERN}$")
    role: Role


class UserPatch(BaseModel):
    role: Role | None = None
    disabled: bool | None = None


def _start(request: Request, response: Response, db, user: User) -> LoggedIn:
    value, csrf = auth.new_session(db, user["id"])
    # Secure when the browser came over TLS: directly, or through a proxy of
    # PREPARE_TRUSTED_PROXIES that says so (uvicorn then takes the scheme from it)
    secure = request.url.scheme == "https"
    response.set_cookie(
        SESSION_COOKIE,
        value,
        httponly=True,
        samesite="strict",
        secure=secure,
        max_age=auth.SESSION_S,
        path="/",
    )
    # readable by the page's script, which echoes it in X-CSRF-Token (double submit)
    response.set_cookie(
        CSRF_COOKIE,
        csrf,
        httponly=False,
        samesite="strict",
        secure=secure,
        max_age=auth.SESSION_S,
        path="/",
    )
    return LoggedIn(user=user, csrf=csrf)


@router.post(
    "/auth/login", dependencies=[PUBLIC], summary="Log in: sets the session and CSRF cookies"
)
async def login(body: LoginIn, request: Request, response: Response, db: DbDep) -> LoggedIn:
    # async, with the check on the password pool: a burst of log-ins holds no request
    # thread, so health and every other route answer meanwhile (prepare._checks)
    client = request.client.host if request.client else ""
    with _throttled(request, body.username, client):
        try:
            user = await auth.authenticate_async(db, body.username, body.password)
        except Unauthorized:  # audited as _guarded does, off the event loop
            await asyncio.to_thread(auth.audit, db, body.username, "login failed", client=client)
            raise
    return await asyncio.to_thread(_logged_in, request, response, db, user, client)


def _logged_in(request: Request, response: Response, db, user, client: str) -> LoggedIn:
    auth.audit(db, user["username"], "login", client=client)
    _trust_device(request, response, user["username"])
    return _start(request, response, db, user)


@contextlib.contextmanager
def _guarded(request: Request, db, username: str, client: str, what: str = "login failed"):
    """A password check under the log-in throttle (``api/_throttle.py``): a failure is
    counted before the check and audited after it."""
    with _throttled(request, username, client):
        try:
            yield
        except Unauthorized:
            auth.audit(db, username, what, client=client)
            raise


def _throttled(request: Request, username: str, client: str):
    """The log-in throttle's attempt for this user, address and device cookie."""
    throttle = request.app.state.login_throttle
    keys = throttle.keys(username, client, request.cookies.get(DEVICE_COOKIE))
    return throttle.attempt(keys)


def _trust_device(request: Request, response: Response, username: str) -> None:
    throttle = request.app.state.login_throttle
    value = request.cookies.get(DEVICE_COOKIE)
    if value is None or not throttle.device_ok(value, username):
        value = throttle.new_device(username)
    response.set_cookie(
        DEVICE_COOKIE,
        value,
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
        max_age=DEVICE_S,
        path="/api/auth",
    )


# the headers proxies add (nginx's X-Real-IP and Via among them): any of them means a proxy;
# so does any name ending in -ip (X-Client-IP, X-Cluster-Client-IP, Fastly-Client-IP, ...)
PROXY_PREFIXES = ("forwarded", "x-forwarded-")
PROXY_HEADERS = frozenset(
    {"x-real-ip", "via", "cf-connecting-ip", "true-client-ip", "client-ip", "x-client-ip"}
)
ORIGIN_HEADERS = ("origin", "referer")  # each, when present, must be this server on loopback


def _proxied(name: str) -> bool:
    n = name.lower()
    return n.startswith(PROXY_PREFIXES) or n in PROXY_HEADERS or n.endswith("-ip")


def _foreign_origin(request: Request) -> str | None:
    """The first origin-bearing header that is not this server on a loopback name (scheme
    http, host 127.0.0.1, ::1 or localhost, this server's port), or None. A browser behind a
    proxy that adds no forwarding header still sends its page's Origin."""
    port = request.url.port or 80
    for name in ORIGIN_HEADERS:
        value = request.headers.get(name)
        if value is None:
            continue
        parts = urlsplit(value)
        try:
            same = (
                parts.scheme == "http"
                and loopback(parts.hostname or "")
                and ((parts.port or 80) == port)
            )
        except ValueError:  # a port that is no number
            same = False
        if not same:
            return f"its {name.capitalize()} {value[:200]!r} is not this server on a loopback name"
    return None


def _demo_refusal(request: Request, settings) -> str | None:
    """Why this request may not log in as the demo lead, or None. Only a browser on this
    machine that reached the app directly by a loopback name: a proxy on the same host also
    connects from loopback, but says so in a forwarding header (or forwards a public Host)."""
    if not settings.demo_login:
        return "PREPARE_DEMO_LOGIN is false"
    client = request.client.host if request.client else ""
    if not loopback(client):
        return f"the client {client!r} is not on this machine (loopback)"
    forwarded = sorted(k for k in request.headers if _proxied(k))
    if forwarded:
        return f"the request came through a proxy ({forwarded[0]} header)"
    name = urlsplit(f"//{request.headers.get('host', '')}").hostname or ""
    if not loopback(name):
        return f"the app was reached as {name!r}, not by a loopback name"
    foreign = _foreign_origin(request)
    if foreign:
        return f"the request came from another page ({foreign})"
    return None


@router.post(
    "/auth/demo",
    dependencies=[PUBLIC],
    summary="Log in as the local demo lead (a browser on this machine "
    "only, reaching the app directly on a loopback name)",
)
def demo_login(request: Request, response: Response, db: DbDep, settings: SettingsDep) -> LoggedIn:
    why = _demo_refusal(request, settings)
    if why is not None:
        raise Forbidden(f"demo log-in refused: {why}", reason=why)
    user = auth.demo_user(db)
    auth.audit(db, user["username"], "login", how="demo auto-login from loopback")
    out = _start(request, response, db, user)
    out["demo"] = True
    return out


@router.get(
    "/auth/me",
    dependencies=[PUBLIC],
    summary="The logged-in user, or null (never a 401: pages ask first)",
)
def me(request: Request, db: DbDep) -> Me:
    try:
        user, _ = identify(request, db)
    except PrepareError:
        user = None
    return Me(user=user)


@router.post("/auth/logout", dependencies=[ANNOTATOR], summary="End this browser session")
def logout(request: Request, response: Response, db: DbDep) -> LoggedOut:
    if request.cookies.get(SESSION_COOKIE):
        auth.end_session(db, request.cookies[SESSION_COOKIE])
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return LoggedOut(logged_out=True)


@router.post("/auth/password", summary="Change the password (required after a one-time one)")
def password(body: PasswordIn, me: Annotator, request: Request, db: DbDep) -> PasswordChanged:
    client = request.client.host if request.client else ""
    with _guarded(request, db, me["username"], client, "password change failed"):
        user = auth.change_password(
            db, me["id"], body.old, body.new, keep_session=request.cookies.get(SESSION_COOKIE)
        )
    auth.audit(db, user["username"], "password changed", user["username"])
    # the other sessions ended; tokens are the user's to revoke, so they are listed
    return PasswordChanged(user=user, tokens=auth.list_tokens(db, user["id"]))


@router.get("/auth/tokens", summary="My API tokens")
def tokens(user: Annotator, db: DbDep) -> Tokens:
    return Tokens(tokens=auth.list_tokens(db, user["id"]))


@router.post("/auth/tokens", status_code=201, summary="A new API token (shown once)")
def new_token(body: TokenIn, user: Annotator, db: DbDep) -> NewToken:
    if user["username"] == auth.DEMO_USER:
        raise Forbidden(
            "the demo lead cannot create API tokens: a token would outlive the "
            "demo session, which ends with the app's process"
        )
    if user.get("token_scope") not in (None, "full"):
        raise Forbidden("a scoped API token cannot make tokens")
    info, token = auth.new_token(
        db, user["id"], body.name, scope=body.scope, expires_days=body.expires_days
    )
    auth.audit(
        db,
        user["username"],
        "token created",
        body.name,
        scope=body.scope,
        expires_days=body.expires_days,
    )
    return NewToken(**info, token=token)


@router.delete("/auth/tokens/{token_id}", summary="Revoke an API token")
def revoke(token_id: int, user: Annotator, db: DbDep) -> Revoked:
    auth.revoke_token(db, user, token_id)
    auth.audit(db, user["username"], "token revoked", str(token_id))
    return Revoked(revoked=token_id)


@router.get("/users", dependencies=[ADMIN], summary="Users (admins)")
def users(db: DbDep) -> Users:
    return Users(users=auth.list_users(db))


@router.post("/users", status_code=201, summary="Create a user with a one-time password")
def create_user(body: UserIn, me: Admin, db: DbDep) -> NewUser:
    user, once = auth.create_user(db, body.username, body.role)
    auth.audit(db, me["username"], "user created", body.username, role=body.role)
    return NewUser(user=user, one_time_password=once)


@router.patch("/users/{user_id}", summary="Change a user's role or disable them")
def patch_user(user_id: int, body: UserPatch, me: Admin, db: DbDep) -> OneUser:
    user = auth.update_user(db, user_id, role=body.role, disabled=body.disabled)
    auth.audit(
        db,
        me["username"],
        "user changed",
        user["username"],
        **body.model_dump(exclude_none=True),
    )
    return OneUser(user=user)


@router.get("/audit", dependencies=[ADMIN], summary="Who did what (admins)")
def audit_log(
    db: DbDep,
    limit: Annotated[int, Query(ge=1, le=2000)] = 200,
    before: Annotated[int | None, Query(description="a page's next: older entries")] = None,
) -> AuditLog:
    entries = auth.audit_entries(db, limit, before)
    more = entries[-1]["id"] if len(entries) == limit else None
    return AuditLog(entries=entries, next=more)
