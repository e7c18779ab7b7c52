"""Who has annotations.db open: every process that connects holds a shared ``flock`` on
``annotations.db.holders`` for as long as it lives, and ``prepare restore`` needs it alone.

A restore run while the app served once succeeded, and the app switched databases under its
users (14 labels visible, then 13). A lock file's presence would block the restore a crash
makes needed; a ``flock`` is the kernel's, so it goes with the process that held it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

from prepare.errors import Conflict

_HELD: dict[str, int] = {}  # this process's shared hold, per lock file: its descriptor


def _lock_path(db_path: Path) -> Path:
    return db_path.with_name(db_path.name + ".holders")


def hold(db_path: Path, *, wait_s: float = 30.0) -> None:
    """Hold the database shared, for the life of this process (once per process). Waits
    while a restore has it alone."""
    key = str(_lock_path(db_path))
    if key in _HELD:
        return
    fd = os.open(key, os.O_RDWR | os.O_CREAT, 0o600)
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() > deadline:
                os.close(fd)
                raise Conflict(
                    f"{db_path} is being restored; start again when it is done"
                ) from None
            time.sleep(0.05)
    _HELD[key] = fd


@contextlib.contextmanager
def alone(db_path: Path) -> Iterator[None]:
    """The database held by this process alone, or Conflict naming who else may hold it."""
    key = str(_lock_path(db_path))
    mine = _HELD.get(key)
    fd = mine if mine is not None else os.open(key, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        if mine is None:
            os.close(fd)
        raise Conflict(
            f"{db_path} is open in another process (`prepare serve`, `prepare worker` or "
            "another prepare command): stop the app and its worker first, then restore",
            database=str(db_path),
        ) from None
    try:
        yield
    finally:
        if mine is None:
            os.close(fd)  # closing lets the lock go
        else:
            fcntl.flock(fd, fcntl.LOCK_SH)  # back to this process's shared hold
