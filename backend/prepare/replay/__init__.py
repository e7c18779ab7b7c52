"""Replay: the Spot model in MuJoCo, shown through viser, replaying a review item.

:class:`ReplayManager` opens one :class:`ReplaySession` per review page: a viser server
on loopback (``host`` 127.0.0.1, a free port read back with ``get_port()``) whose every
client gets its own robot and controls, and one time cursor shared with the page.
"""

from __future__ import annotations

import threading
import time

import sqlite_utils

from prepare.errors import NotFound, PrepareError
from prepare.ingest import get_run, load_arrays
from prepare.replay._scene import SpotScene
from prepare.replay._session import CONTEXT_NS, ReplayData, ReplaySession
from prepare.settings import Settings

__all__ = ["CONTEXT_NS", "ReplayData", "ReplayManager", "ReplaySession", "SpotScene"]

IDLE_S = 600.0


class ReplayManager:
    def __init__(self, settings: Settings, *, host: str = "127.0.0.1") -> None:
        self.settings, self.host = settings, host
        self.sessions: dict[str, ReplaySession] = {}
        self._lock = threading.Lock()

    def open(self, db: sqlite_utils.Database, *, run_id: int, start_ns: int, end_ns: int,
             onset_ns: int | None = None, context_ns: int = CONTEXT_NS) -> ReplaySession:
        """A new session for ``[start_ns, end_ns)`` of a run, with context either side."""
        run, lo, hi = self._range(db, run_id, start_ns, end_ns, context_ns)
        data = ReplayData(load_arrays(self.settings.data_dir, run.sha256), lo, hi)
        if len(data.t_ns) < 2:
            raise PrepareError(f"run {run_id} has fewer than 2 samples in [{lo}, {hi})")
        self.close_idle()
        session = ReplaySession(run_id=run_id, data=data, item=(start_ns, end_ns),
                                onset_ns=onset_ns, host=self.host)
        session.set_cursor(max(lo, start_ns), source="open")
        with self._lock:
            self.sessions[session.id] = session
        return session

    def load(self, db: sqlite_utils.Database, session_id: str, *, run_id: int, start_ns: int,
             end_ns: int, onset_ns: int | None = None,
             context_ns: int = CONTEXT_NS) -> ReplaySession:
        """Switch an open session to another item: the viewer keeps its connection."""
        session = self.get(session_id)
        run, lo, hi = self._range(db, run_id, start_ns, end_ns, context_ns)
        data = ReplayData(load_arrays(self.settings.data_dir, run.sha256), lo, hi)
        session.load(run_id=run_id, data=data, item=(start_ns, end_ns), onset_ns=onset_ns)
        return session

    def _range(self, db, run_id: int, start_ns: int, end_ns: int, context_ns: int):
        if end_ns <= start_ns:
            raise PrepareError(f"end_ns={end_ns} must be after start_ns={start_ns}")
        run = get_run(db, run_id)
        lo, hi = max(run.start_ns, start_ns - context_ns), min(run.end_ns, end_ns + context_ns)
        if hi <= lo:
            raise PrepareError(f"[{start_ns}, {end_ns}) lies outside run {run_id} "
                               f"[{run.start_ns}, {run.end_ns})")
        return run, lo, hi

    def get(self, session_id: str) -> ReplaySession:
        with self._lock:
            session = self.sessions.get(session_id)
        if session is None:
            raise NotFound(f"replay session {session_id!r} does not exist (or was closed)")
        session.last_used = time.monotonic()
        return session

    def close(self, session_id: str) -> None:
        with self._lock:
            session = self.sessions.pop(session_id, None)
        if session is not None:
            session.close()

    def close_idle(self, idle_s: float = IDLE_S) -> None:
        now = time.monotonic()
        for sid, s in list(self.sessions.items()):
            if now - s.last_used > idle_s and not s.clients:
                self.close(sid)

    def close_all(self) -> None:
        for sid in list(self.sessions):
            self.close(sid)
