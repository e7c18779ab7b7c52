"""FastAPI dependencies: the settings the app was built with, a per-request database, and
each route's access rule (:class:`AccessRule`), which gives the route its caller."""

from __future__ import annotations

import dataclasses
from collections.abc import AsyncIterator
from typing import Annotated

import sqlite_utils
from fastapi import Depends
from fastapi.exceptions import RequestValidationError
from starlette.requests import HTTPConnection

from prepare.auth import User
from prepare.db import connect
from prepare.errors import Unauthorized
from prepare.roles import ROLES
from prepare.settings import Settings


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


async def get_db(
    settings: Annotated[Settings, Depends(get_settings)],
) -> AsyncIterator[sqlite_utils.Database]:
    # sqlite3 connections belong to one thread: one per request, closed after it. Opening one
    # takes well under a millisecond, so it runs on the event loop: a sync dependency would
    # cost a hop to the thread pool and back, which took longer than the work on this machine.
    db = connect(settings)
    try:
        yield db
    finally:
        db.close()


RULE_NAMES = ("public", *ROLES)


@dataclasses.dataclass(frozen=True)
class AccessRule:
    """A route's access rule, declared as its dependency: the least role that may call it
    (or ``public``). ``access.rules`` reads them off the routes, and ``access.authorize``
    (the app-wide dependency, solved before a route's own) checks the caller against them;
    as a dependency it gives the route that caller."""

    rule: str

    def __post_init__(self) -> None:
        if self.rule not in RULE_NAMES:
            raise ValueError(f"access rule {self.rule!r}; expected one of {RULE_NAMES}")

    def __call__(self, conn: HTTPConnection) -> User | None:
        user = getattr(conn.state, "user", None)
        if user is None and self.rule != "public":
            raise Unauthorized("log in first (a session cookie or an API token)")
        return user


SettingsDep = Annotated[Settings, Depends(get_settings)]
DbDep = Annotated[sqlite_utils.Database, Depends(get_db)]
Annotator = Annotated[User, Depends(AccessRule("annotator"))]
"""The caller of a route any logged-in user may call (an annotator or higher)."""
Lead = Annotated[User, Depends(AccessRule("lead"))]
"""The caller of a route for leads and admins."""
Admin = Annotated[User, Depends(AccessRule("admin"))]
"""The caller of a route for admins."""
PUBLIC, ANNOTATOR, LEAD, ADMIN = (Depends(AccessRule(r)) for r in RULE_NAMES)
"""The same rules for a route that does not need the caller: ``dependencies=[LEAD]``."""


INT64 = 2**63  # ids and times are SQLite's 64-bit integers


async def bounded_ints(conn: HTTPConnection) -> None:
    """The app-wide check that an integer in a path or query is a 64-bit one (422, as a
    schema mismatch; :func:`int64_schema` says so in the OpenAPI). Past that range it could
    only fail deeper, at the database."""
    for where, items in (("path", conn.path_params), ("query", conn.query_params)):
        for key, value in items.items():
            digits = value.removeprefix("-") if isinstance(value, str) else ""
            if digits.isdigit() and len(digits) >= 19 and not -INT64 <= int(value) < INT64:
                raise RequestValidationError(
                    [{"loc": (where, key), "msg": "must be a 64-bit integer", "type": "int64"}]
                )


def int64_schema(spec: dict) -> dict:
    """Give every integer parameter of an OpenAPI ``spec`` without bounds the 64-bit range
    :func:`bounded_ints` enforces."""
    for ops in spec.get("paths", {}).values():
        for op in ops.values():
            for param in op.get("parameters", []) if isinstance(op, dict) else []:
                for schema in [param.get("schema", {}), *param.get("schema", {}).get("anyOf", [])]:
                    if schema.get("type") == "integer":
                        schema.setdefault("minimum", -INT64)
                        schema.setdefault("maximum", INT64 - 1)
    return spec
