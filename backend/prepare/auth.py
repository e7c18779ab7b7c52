"""Users, roles, browser sessions, API tokens and the audit log.

Roles rank annotator < lead < admin: an annotator reviews and sees their own stats; a lead
also uploads, adjudicates, trains, promotes and downloads models and sees every stat; an
admin also manages users. Passwords are hashed with argon2id; sessions and tokens are
random values of which only the sha256 is stored.
"""

from __future__ import annotations

import asyncio
import datetime as _dt
import hashlib
import json
import re
import secrets
import sqlite3
import time
from collections.abc import Callable
from typing import Any, NotRequired

import sqlite_utils
from typing_extensions import TypedDict

from prepare import _checks as checks
from prepare._passwords import MIN_PASSWORD as MIN_PASSWORD  # the page shows it
from prepare._passwords import check_password
from prepare.db import inserted_id, transaction, utcnow
from prepare.errors import BadRequest, Conflict, NotFound, Unauthorized, Unavailable
from prepare.records import Stamp, record
from prepare.roles import ROLES, SCOPES, Role, Scope

SESSION_S = 12 * 3600
DEMO_USER = "demo"
USERNAME_PATTERN = r"[A-Za-z0-9._-]{1,64}"  # ASCII: the same rule in the API schema


@record()
class User(TypedDict):
    """A user as the app shows them; ``token_scope`` when they came with an API token."""

    id: int
    username: str
    role: Role
    must_change: bool
    disabled: bool
    created_at: Stamp
    token_scope: NotRequired[Scope | None]


@record()
class TokenInfo(TypedDict):
    id: int
    name: str
    scope: Scope
    created_at: Stamp
    expires_at: float | None
    revoked_at: Stamp | None
    last_used_at: Stamp | None


@record()
class TokenMade(TypedDict):
    id: int
    name: str
    user_id: int
    scope: Scope
    expires_at: float | None


@record()
class AuditEntry(TypedDict):
    id: int
    at: Stamp
    actor: str
    action: str
    target: str
    detail: dict[str, Any]


def _hasher():
    # here, not at the top: keeps argon2 out of start-up
    from argon2 import PasswordHasher

    return PasswordHasher()


def _sha(value: str) -> str:
    return hashlib.sha256(value.encode()).hexdigest()


def _public(row: dict[str, Any]) -> User:
    return User(
        id=row["id"],
        username=row["username"],
        role=row["role"],
        must_change=bool(row["must_change"]),
        disabled=bool(row["disabled"]),
        created_at=row["created_at"],
    )


def _check_role(role: str) -> None:
    if role not in ROLES:
        raise BadRequest(f"role {role!r}; expected one of {', '.join(ROLES)}", role=role)


def _random_password(username: str, nbytes: int = 12) -> str:
    """A random password that passes the rules: one may contain a short user name ("0" is
    in about one in five of 16 characters, "demo" in one in 36,000 of 32), and then the
    user could not be made."""
    while username.lower() in (password := secrets.token_urlsafe(nbytes)).lower():
        pass
    return password


def create_user(
    db: sqlite_utils.Database, username: str, role: str, *, password: str | None = None
) -> tuple[User, str | None]:
    """A new user; without ``password`` a random one-time one is made (and returned once)."""
    _check_role(role)
    if not re.fullmatch(USERNAME_PATTERN, username):
        raise BadRequest(f"username {username!r}: 1-64 letters, digits, '.', '-' or '_'")
    one_time = password is None
    password = password or _random_password(username)
    check_password(password, username)
    try:
        cur = db.execute(
            "INSERT INTO users (username, role, password_hash, must_change, "
            "created_at) VALUES (?, ?, ?, ?, ?)",
            [username, role, _hasher().hash(password), int(one_time), utcnow()],
        )
    except sqlite3.IntegrityError:
        if db.execute("SELECT 1 FROM users WHERE username = ?", [username]).fetchone():
            raise Conflict(f"user {username!r} exists already", username=username) from None
        raise
    return get_user(db, inserted_id(cur)), (password if one_time else None)


def get_user(db: sqlite_utils.Database, ref: int | str) -> User:
    rows = list(db.query("SELECT * FROM users WHERE id = ? OR username = ?", [ref, str(ref)]))
    if not rows:
        raise NotFound(f"user {ref!r} does not exist")
    return _public(rows[0])


def list_users(db: sqlite_utils.Database) -> list[User]:
    return [_public(r) for r in db.query("SELECT * FROM users ORDER BY id")]


def update_user(db, user_id: int, *, role: str | None = None, disabled: bool | None = None) -> User:
    get_user(db, user_id)
    if role is not None:
        _check_role(role)
        db.execute("UPDATE users SET role = ? WHERE id = ?", [role, user_id])
    if disabled is not None:
        db.execute("UPDATE users SET disabled = ? WHERE id = ?", [int(disabled), user_id])
        if disabled:
            db.execute("DELETE FROM sessions WHERE user_id = ?", [user_id])
    return get_user(db, user_id)


def _verify(rows: list[dict[str, Any]], password: str) -> Callable[[], object]:
    def check() -> object:
        return _hasher().verify(rows[0]["password_hash"], password)

    return check


def _calibration() -> object:
    return _hasher().hash("a password no one has")


def _checked(rows: list[dict[str, Any]], outcome: BaseException | None) -> User:
    """The user of a check's rows, or the check's failure in the API's words: a wrong
    password (or a disabled account, which answers the same) is Unauthorized; argon2 failing
    in itself (no memory for the hash) is the server's: Unavailable, never counted as a
    wrong password."""
    # here, not at the top: keeps argon2 out of start-up
    from argon2.exceptions import InvalidHashError, VerifyMismatchError

    if isinstance(outcome, VerifyMismatchError | InvalidHashError) or not rows:
        raise Unauthorized("wrong username or password") from None
    if outcome is not None:
        raise Unavailable(
            f"the password could not be checked ({type(outcome).__name__}: {outcome}); "
            "try again in a moment",
            retry_after=5,
        ) from None
    if rows[0]["disabled"]:
        # the same answer as a wrong password: a disabled account tells nothing about it
        raise Unauthorized("wrong username or password") from None
    return _public(rows[0])


def authenticate(db: sqlite_utils.Database, username: str, password: str) -> User:
    """The user whose password this is, checked on the password pool (``prepare._checks``);
    a name no user has waits as long as a check takes, without one."""
    rows = list(db.query("SELECT * FROM users WHERE username = ?", [username]))
    if not rows:
        time.sleep(checks.typical_s(_calibration))
        return _checked(rows, None)
    future = checks.submit(_verify(rows, password))  # a full pool: 429, before the try
    try:
        future.result()
    except Exception as exc:  # argon2's own errors, or no memory for the hash
        return _checked(rows, exc)
    return _checked(rows, None)


async def authenticate_async(db: sqlite_utils.Database, username: str, password: str) -> User:
    """:func:`authenticate` for an ``async`` route: the wait and the check leave the event
    loop and the request threads free."""
    query = "SELECT * FROM users WHERE username = ?"
    rows = await asyncio.to_thread(lambda: list(db.query(query, [username])))
    if not rows:
        await asyncio.sleep(await asyncio.to_thread(checks.typical_s, _calibration))
        return _checked(rows, None)
    future = checks.submit(_verify(rows, password))  # a full pool: 429, before the try
    try:
        await asyncio.wrap_future(future)
    except Exception as exc:  # argon2's own errors, or no memory for the hash
        return _checked(rows, exc)
    return _checked(rows, None)


def change_password(
    db, user_id: int, old: str, new: str, *, keep_session: str | None = None
) -> User:
    """Set a new password and end every other browser session of the user (all but the
    session whose cookie is ``keep_session``); API tokens stay, listed for the user to
    revoke (a robot bridge should not stop because a person changed a password)."""
    user = get_user(db, user_id)
    authenticate(db, user["username"], old)
    if new == old:
        raise BadRequest("the new password must differ from the old one")
    check_password(new, user["username"])
    with transaction(db):
        db.execute(
            "UPDATE users SET password_hash = ?, must_change = 0 WHERE id = ?",
            [_hasher().hash(new), user_id],
        )
        db.execute(
            "DELETE FROM sessions WHERE user_id = ? AND id != ?",
            [user_id, _sha(keep_session) if keep_session else ""],
        )
    return get_user(db, user_id)


def new_session(db, user_id: int) -> tuple[str, str]:
    """(cookie value, CSRF token) of a new browser session."""
    value, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(24)
    db.execute(
        "INSERT INTO sessions VALUES (?, ?, ?, ?, ?)",
        [_sha(value), user_id, csrf, utcnow(), time.time() + SESSION_S],
    )
    return value, csrf


def session_user(db, value: str) -> tuple[User, str] | None:
    rows = list(
        db.query(
            "SELECT u.*, s.csrf FROM sessions s JOIN users u ON u.id = s.user_id "
            "WHERE s.id = ? AND s.expires_at > ? AND u.disabled = 0",
            [_sha(value), time.time()],
        )
    )
    return (_public(rows[0]), rows[0]["csrf"]) if rows else None


def end_session(db, value: str) -> None:
    db.execute("DELETE FROM sessions WHERE id = ?", [_sha(value)])


def new_token(
    db, user_id: int, name: str, *, scope: Scope = "full", expires_days: float | None = None
) -> tuple[TokenMade, str]:
    """A new API token (returned once): ``scope`` read (GET and websockets), annotate (also
    labels, the queue and replays) or full; ``expires_days`` None for no expiry."""
    if scope not in SCOPES:
        raise BadRequest(f"scope {scope!r}; expected one of {', '.join(SCOPES)}", scope=scope)
    if expires_days is not None and not 0 < expires_days <= 3650:
        raise BadRequest(f"expires_days={expires_days} must be in (0, 3650]")
    token = "pp_" + secrets.token_urlsafe(32)
    expires = None if expires_days is None else time.time() + expires_days * 86400
    cur = db.execute(
        "INSERT INTO api_tokens (user_id, name, token_hash, created_at, scope, "
        "expires_at) VALUES (?, ?, ?, ?, ?, ?)",
        [user_id, name[:64] or "token", _sha(token), utcnow(), scope, expires],
    )
    made = TokenMade(
        id=inserted_id(cur), name=name, user_id=user_id, scope=scope, expires_at=expires
    )
    return made, token


def token_user(db, token: str) -> User | None:
    rows = list(
        db.query(
            "SELECT u.*, t.id AS token_id, t.last_used_at AS token_used, t.scope "
            "AS token_scope FROM api_tokens t JOIN users u ON u.id = t.user_id "
            "WHERE t.token_hash = ? AND t.revoked_at IS NULL AND u.disabled = 0 "
            "AND (t.expires_at IS NULL OR t.expires_at > ?)",
            [_sha(token), time.time()],
        )
    )
    if not rows:
        return None
    # At most one write a minute per token, decided here: even an UPDATE that matches no row
    # takes SQLite's write lock, and one per request serialised the whole API behind it.
    now = utcnow()
    cutoff = (_dt.datetime.fromisoformat(now) - _dt.timedelta(seconds=60)).isoformat(
        timespec="milliseconds"
    )
    if rows[0]["token_used"] is None or rows[0]["token_used"] < cutoff:
        with transaction(db):
            db.execute(
                "UPDATE api_tokens SET last_used_at = ? WHERE id = ?", [now, rows[0]["token_id"]]
            )
    user = _public(rows[0])
    user["token_scope"] = rows[0]["token_scope"]
    return user


def list_tokens(db, user_id: int) -> list[TokenInfo]:
    return list(
        db.query(  # type: ignore[arg-type]
            "SELECT id, name, scope, created_at, expires_at, revoked_at, "
            "last_used_at FROM api_tokens WHERE user_id = ? ORDER BY id",
            [user_id],
        )
    )


def revoke_token(db, user: User, token_id: int) -> None:
    rows = list(db.query("SELECT user_id FROM api_tokens WHERE id = ?", [token_id]))
    if not rows or (rows[0]["user_id"] != user["id"] and user["role"] != "admin"):
        raise NotFound(f"token {token_id} does not exist")
    db.execute("UPDATE api_tokens SET revoked_at = ? WHERE id = ?", [utcnow(), token_id])


def audit(db, actor: str, action: str, target: str = "", **detail: Any) -> None:
    db.execute(
        "INSERT INTO audit_log (at, actor, action, target, detail) VALUES (?, ?, ?, ?, ?)",
        [utcnow(), actor, action, str(target), json.dumps(detail, default=str)],
    )


def audit_entries(db, limit: int = 200, before: int | None = None) -> list[AuditEntry]:
    """The newest ``limit`` entries with ids under ``before``, newest first."""
    rows = db.query(
        "SELECT * FROM audit_log WHERE id < ? ORDER BY id DESC LIMIT ?",
        [2**63 - 1 if before is None else before, limit],
    )
    return [
        AuditEntry(
            id=r["id"],
            at=r["at"],
            actor=r["actor"],
            action=r["action"],
            target=r["target"],
            detail=json.loads(r["detail"]),
        )
        for r in rows
    ]


def ensure_admin(db: sqlite_utils.Database) -> str | None:
    """On first start (no users), an admin with a one-time password, returned to print once."""
    with transaction(db):
        if db.execute("SELECT COUNT(*) FROM users WHERE role = 'admin'").fetchone()[0]:
            return None
        _, password = create_user(db, "admin", "admin")
    return password


def end_demo_sessions(db: sqlite_utils.Database) -> int:
    """Revoke the demo lead's sessions and tokens (at start-up: demo sessions live as long as
    the process that made them, so a restart with the demo log-in off leaves none)."""
    with transaction(db):
        rows = list(db.query("SELECT id FROM users WHERE username = ?", [DEMO_USER]))
        if not rows:
            return 0
        n = db.execute("DELETE FROM sessions WHERE user_id = ?", [rows[0]["id"]]).rowcount
        db.execute(
            "UPDATE api_tokens SET revoked_at = ? WHERE user_id = ? AND revoked_at IS NULL",
            [utcnow(), rows[0]["id"]],
        )
    return n


def demo_user(db: sqlite_utils.Database) -> User:
    """The demo lead (logged in automatically from loopback only; see api.auth)."""
    try:
        return get_user(db, DEMO_USER)
    except NotFound:
        return create_user(db, DEMO_USER, "lead", password=_random_password(DEMO_USER, 24))[0]
