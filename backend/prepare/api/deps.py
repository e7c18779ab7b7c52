"""FastAPI dependencies: the settings the app was built with and a per-request database."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

import sqlite_utils
from fastapi import Depends
from starlette.requests import HTTPConnection

from prepare.db import connect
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


SettingsDep = Annotated[Settings, Depends(get_settings)]
DbDep = Annotated[sqlite_utils.Database, Depends(get_db)]
