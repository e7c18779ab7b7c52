"""FastAPI dependencies: the settings the app was built with and a per-request database."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

import sqlite_utils
from fastapi import Depends
from starlette.requests import HTTPConnection

from prepare.db import connect
from prepare.settings import Settings


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def get_db(settings: Annotated[Settings, Depends(get_settings)]) -> Iterator[sqlite_utils.Database]:
    # sqlite3 connections belong to one thread: one per request, closed after it.
    db = connect(settings)
    try:
        yield db
    finally:
        db.close()


SettingsDep = Annotated[Settings, Depends(get_settings)]
DbDep = Annotated[sqlite_utils.Database, Depends(get_db)]
