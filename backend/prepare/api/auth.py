"""Routes for logging in and out, passwords, API tokens, users (admins) and the audit log."""

from __future__ import annotations

import ipaddress
from typing import Any, Literal

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, Field

from prepare import auth
from prepare.api.access import CSRF_COOKIE, SESSION_COOKIE
from prepare.api.deps import DbDep, SettingsDep
from prepare.errors import Forbidden, PrepareError

router = APIRouter(prefix="/api", tags=["auth"])


class LoginIn(BaseModel):
    username: str = Field(max_length=64)
    password: str = Field(max_length=256)


class PasswordIn(BaseModel):
    old: str = Field(max_length=256)
    new: str = Field(max_length=256)


class TokenIn(BaseModel):
    name: str = Field("token", max_length=64)


class UserIn(BaseModel):
    username: str = Field(max_length=64)
    role: Literal["annotator", "lead", "admin"]


class UserPatch(BaseModel):
    role: Literal["annotator", "lead", "admin"] | None = None
    disabled: bool | None = None


def _start(response: Response, db, user: dict, settings) -> dict[str, Any]:
    value, csrf = auth.new_session(db, user["id"])
    # not Secure: the app serves plain http on loopback or a lab network (TLS is a proxy's job)
    response.set_cookie(SESSION_COOKIE, value, httponly=True, samesite="strict",
                        secure=False, max_age=auth.SESSION_S, path="/")
    # readable by the page's script, which echoes it in X-CSRF-Token (double submit)
    response.set_cookie(CSRF_COOKIE, csrf, httponly=False, samesite="strict", secure=False,
                        max_age=auth.SESSION_S, path="/")
    return {"user": user, "csrf": csrf}


@router.post("/auth/login", summary="Log in: sets the session and CSRF cookies")
def login(body: LoginIn, response: Response, db: DbDep, settings: SettingsDep) -> dict[str, Any]:
    user = auth.authenticate(db, body.username, body.password)
    auth.audit(db, user["username"], "login")
    return _start(response, db, user, settings)


def loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


@router.post("/auth/demo", summary="Log in as the local demo lead (loopback-bound apps only)")
def demo_login(response: Response, db: DbDep, settings: SettingsDep) -> dict[str, Any]:
    if not (settings.demo_login and loopback(settings.host)):
        raise Forbidden("demo log-in is off: it works only when the app binds 127.0.0.1 and "
                        "PREPARE_DEMO_LOGIN is true")
    user = auth.demo_user(db)
    auth.audit(db, user["username"], "login", how="demo auto-login on loopback")
    return _start(response, db, user, settings) | {"demo": True}


@router.get("/auth/me", summary="The logged-in user, or null (never a 401: pages ask first)")
def me(request: Request, db: DbDep) -> dict[str, Any]:
    from prepare.api.access import identify
    try:
        user, _ = identify(request, db)
    except PrepareError:
        user = None
    return {"user": user}


@router.post("/auth/logout", summary="End this browser session")
def logout(request: Request, response: Response, db: DbDep) -> dict[str, Any]:
    if request.cookies.get(SESSION_COOKIE):
        auth.end_session(db, request.cookies[SESSION_COOKIE])
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return {"logged_out": True}


@router.post("/auth/password", summary="Change the password (required after a one-time one)")
def password(body: PasswordIn, request: Request, db: DbDep) -> dict[str, Any]:
    user = auth.change_password(db, request.state.user["id"], body.old, body.new)
    auth.audit(db, user["username"], "password changed", user["username"])
    return {"user": user}


@router.get("/auth/tokens", summary="My API tokens")
def tokens(request: Request, db: DbDep) -> dict[str, Any]:
    return {"tokens": auth.list_tokens(db, request.state.user["id"])}


@router.post("/auth/tokens", status_code=201, summary="A new API token (shown once)")
def new_token(body: TokenIn, request: Request, db: DbDep) -> dict[str, Any]:
    user = request.state.user
    info, token = auth.new_token(db, user["id"], body.name)
    auth.audit(db, user["username"], "token created", body.name)
    return info | {"token": token}


@router.delete("/auth/tokens/{token_id}", summary="Revoke an API token")
def revoke(token_id: int, request: Request, db: DbDep) -> dict[str, Any]:
    auth.revoke_token(db, request.state.user, token_id)
    auth.audit(db, request.state.user["username"], "token revoked", token_id)
    return {"revoked": token_id}


@router.get("/users", summary="Users (admins)")
def users(db: DbDep) -> dict[str, Any]:
    return {"users": auth.list_users(db)}


@router.post("/users", status_code=201, summary="Create a user with a one-time password")
def create_user(body: UserIn, request: Request, db: DbDep) -> dict[str, Any]:
    user, once = auth.create_user(db, body.username, body.role)
    auth.audit(db, request.state.user["username"], "user created", body.username, role=body.role)
    return {"user": user, "one_time_password": once}


@router.patch("/users/{user_id}", summary="Change a user's role or disable them")
def patch_user(user_id: int, body: UserPatch, request: Request, db: DbDep) -> dict[str, Any]:
    user = auth.update_user(db, user_id, role=body.role, disabled=body.disabled)
    auth.audit(db, request.state.user["username"], "user changed", user["username"],
               **body.model_dump(exclude_none=True))
    return {"user": user}


@router.get("/audit", summary="Who did what (admins)")
def audit_log(db: DbDep, limit: int = 200) -> dict[str, Any]:
    return {"entries": auth.audit_entries(db, max(1, min(limit, 2000)))}
