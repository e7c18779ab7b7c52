"""Replay: the Spot model in MuJoCo, shown through viser, replaying a review item.

:class:`ReplayManager` opens one :class:`ReplaySession` per review page: a viser server
on loopback (``host`` 127.0.0.1, a free port read back with ``get_port()``) whose every
client gets its own robot and controls, and one time cursor shared with the page.
"""

from __future__ import annotations

import threading
import time

import sqlite_utils

from prepare.errors import BadRequest, NotFound, TooManyRequests
from prepare.ingest import get_run, load_arrays
from prepare.replay._guard import RELAY_HEADER
from prepare.replay._scene import SpotScene
from prepare.replay._session import (
    CONTEXT_NS,
    Framing,
    ItemRange,
    ReplayData,
    ReplaySession,
    ReplayState,
)
from prepare.settings import Settings

__all__ = [
    "CONTEXT_NS",
    "RELAY_HEADER",
    "Framing",
    "ItemRange",
    "ReplayData",
    "ReplayManager",
    "ReplaySession",
    "ReplayState",
    "SpotScene",
]

IDLE_S = 600.0  # a session nobody used for this long, with no viewer, is closed
REAP_EVERY_S = 60.0
MAX_PER_USER = 3  # each session is a viser server: two threads, four descriptors
MAX_SESSIONS = 20
# each role's share of MAX_SESSIONS, so that a handful of accounts of one role cannot hold
# every session: annotators review most, a lead or admin must still get a replay
ROLE_SHARE = {"annotator": 14, "lead": 4, "admin": 2}
PAUSED = "paused: no one used it for {minutes:g} min (click to resume)"
TAKEN_OVER = (
    f"taken over by a newer page of yours (each user has at most {MAX_PER_USER} replays open)"
)


class ReplayManager:
    """The open replay sessions: opens one per review page within the per-user and per-role
    limits, finds a session for its owner, and closes the idle ones (the reaper)."""

    def __init__(self, settings: Settings, *, host: str = "127.0.0.1") -> None:
        self.settings, self.host = settings, host
        self.sessions: dict[str, ReplaySession] = {}
        self._lock = threading.Lock()
        self._opening: dict[tuple[str, str], int] = {}  # (owner, role): sessions being made
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None

    def start_reaper(self, every_s: float | None = None) -> None:
        """Close idle sessions every ``every_s`` in a thread (not only when one opens):
        default every minute, or a third of PREPARE_REPLAY_IDLE_S when that is shorter."""
        every_s = every_s or min(REAP_EVERY_S, self.settings.replay_idle_s / 3)

        def loop() -> None:
            while not self._stop.wait(every_s):
                self.close_idle()

        self._reaper = threading.Thread(target=loop, name="replay-reaper", daemon=True)
        self._reaper.start()

    def _reserve(self, owner: str, role: str) -> None:
        """Take a slot for ``owner``. Past their cap, the session they acted on least
        recently is closed for it: a user's new page takes over (a closed tab leaves
        its session behind). A page's own polling does not count as use.
        Past their role's share (:data:`ROLE_SHARE`) or the server's cap: 429."""
        with self._lock:
            mine = [s for s in self.sessions.values() if s.owner == owner]
            victim = None
            if len(mine) + self._opening.get((owner, role), 0) >= MAX_PER_USER:
                if not mine:
                    raise TooManyRequests(
                        f"{owner} has {MAX_PER_USER} replay sessions opening; at most "
                        f"{MAX_PER_USER} per user: try again in a moment",
                        limit=MAX_PER_USER,
                    )
                victim = min(mine, key=lambda s: s.last_action)
                del self.sessions[victim.id]  # the slot is the new page's from now
                mine.remove(victim)
            if victim is None:
                self._check_room(role)
            key = (owner, role)
            self._opening[key] = self._opening.get(key, 0) + 1
        if victim is not None:
            self._end(victim, TAKEN_OVER)

    def _check_room(self, role: str) -> None:
        """429 past the server's cap or the role's share (the lock held)."""
        held = len(self.sessions) + sum(self._opening.values())
        if held >= MAX_SESSIONS:
            raise TooManyRequests(
                f"{MAX_SESSIONS} replay sessions are open, the most the server holds: try "
                "again later",
                limit=MAX_SESSIONS,
            )
        share = ROLE_SHARE.get(role, MAX_SESSIONS)
        ours = sum(1 for s in self.sessions.values() if s.role == role) + sum(
            n for (_, r), n in self._opening.items() if r == role
        )
        if ours >= share:
            raise TooManyRequests(
                f"the {share} replay sessions users of role {role!r} may hold are open: try "
                "again later, or close a review page",
                limit=share,
                role=role,
            )

    def _release(self, owner: str, role: str) -> None:
        with self._lock:
            self._opening[(owner, role)] -= 1
            if not self._opening[(owner, role)]:
                del self._opening[(owner, role)]

    def open(
        self,
        db: sqlite_utils.Database,
        *,
        run_id: int,
        start_ns: int,
        end_ns: int,
        onset_ns: int | None = None,
        context_ns: int = CONTEXT_NS,
        owner: str = "",
        role: str = "",
    ) -> ReplaySession:
        """A new session of ``owner`` (of ``role``) for ``[start_ns, end_ns)`` of a run, with
        context either side. Past :data:`MAX_PER_USER` of theirs it takes over their least
        recently used session (whose page is told); 429 past the role's share or
        :data:`MAX_SESSIONS` in all."""
        run, lo, hi = self._range(db, run_id, start_ns, end_ns, context_ns)
        data = ReplayData(load_arrays(self.settings.data_dir, run), lo, hi, run.robot)
        if len(data.t_ns) < 2:
            raise BadRequest(f"run {run_id} has fewer than 2 samples in [{lo}, {hi})")
        self.close_idle()
        self._reserve(owner, role)
        try:
            session = ReplaySession(
                run_id=run_id, data=data, item=(start_ns, end_ns), onset_ns=onset_ns, host=self.host
            )
            session.owner, session.role = owner, role
            session.set_cursor(max(lo, start_ns), source="open")
            with self._lock:
                self.sessions[session.id] = session
        finally:
            self._release(owner, role)
        return session

    def load(
        self,
        db: sqlite_utils.Database,
        session_id: str,
        *,
        run_id: int,
        start_ns: int,
        end_ns: int,
        onset_ns: int | None = None,
        context_ns: int = CONTEXT_NS,
        owner: str | None = None,
    ) -> ReplaySession:
        """Switch an open session to another item: the viewer keeps its connection."""
        session = self.get(session_id, owner)
        run, lo, hi = self._range(db, run_id, start_ns, end_ns, context_ns)
        data = ReplayData(load_arrays(self.settings.data_dir, run), lo, hi, run.robot)
        session.load(run_id=run_id, data=data, item=(start_ns, end_ns), onset_ns=onset_ns)
        return session

    def _range(self, db, run_id: int, start_ns: int, end_ns: int, context_ns: int):
        if end_ns <= start_ns:
            raise BadRequest(f"end_ns={end_ns} must be after start_ns={start_ns}")
        run = get_run(db, run_id)
        lo, hi = max(run.start_ns, start_ns - context_ns), min(run.end_ns, end_ns + context_ns)
        if hi <= lo:
            raise BadRequest(
                f"[{start_ns}, {end_ns}) lies outside run {run_id} [{run.start_ns}, {run.end_ns})"
            )
        return run, lo, hi

    def get(self, session_id: str, owner: str | None = None) -> ReplaySession:
        """The session; another user's (``owner`` given and not theirs) does not exist."""
        with self._lock:
            session = self.sessions.get(session_id)
        if session is None or (owner is not None and session.owner != owner):
            raise NotFound(f"replay session {session_id!r} does not exist (or was closed)")
        session.last_used = time.monotonic()
        return session

    def close(self, session_id: str, why: str = "closed") -> None:
        with self._lock:
            session = self.sessions.pop(session_id, None)
        if session is not None:
            self._end(session, why)

    @staticmethod
    def _end(session: ReplaySession, why: str) -> None:
        """Close a session and tell its page why (its cursor socket's listener)."""
        for listener in list(session.listeners):
            listener(session.cursor_ns, f"closed: {why}")
        session.close()

    def close_idle(self, idle_s: float = IDLE_S) -> None:
        """Close the sessions no page uses (no viewer for ``idle_s``), and those whose page is
        open but saw no user action for PREPARE_REPLAY_IDLE_S: that page offers to resume."""
        now, quiet = time.monotonic(), self.settings.replay_idle_s
        for sid, s in list(self.sessions.items()):
            if now - s.last_action > quiet:
                self.close(sid, PAUSED.format(minutes=round(quiet / 60, 1)))
            elif now - s.last_used > idle_s and not s.clients:
                self.close(sid)

    def close_all(self) -> None:
        self._stop.set()
        for sid in list(self.sessions):
            self.close(sid)
