"""What a damaged write-ahead log would lose, read before SQLite opens the database.

After a crash the committed transactions may still be only in ``annotations.db-wal``.
SQLite replays its frames up to the first one whose salts or running checksum do not
match, and silently drops the rest, and the integrity check of what remains passes. So
before the first connection, the WAL is walked as SQLite will walk it (the format:
https://www.sqlite.org/fileformat.html#the_write_ahead_log), and the commit frames of the
WAL's current generation (its salts) that lie beyond the replayed part are counted: each
is a committed transaction that will be lost. Frames with other salts are left over from
an earlier generation and are ignored by design, as SQLite ignores them.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

HEADER, FRAME_HEADER = 32, 24
MAGIC = (0x377F0682, 0x377F0683)
MAX_CHECKED = 256 * 1024 * 1024  # bigger logs are not walked (start-up must stay quick)


def _checksum(data: bytes, s0: int, s1: int, big: bool) -> tuple[int, int]:
    words = struct.unpack(f"{'>' if big else '<'}{len(data) // 4}I", data)
    mask = 0xFFFFFFFF
    for k in range(0, len(words), 2):
        s0 = (s0 + words[k] + s1) & mask
        s1 = (s1 + words[k + 1] + s0) & mask
    return s0, s1


def wal_losses(db_path: Path) -> dict[str, Any] | None:
    """None when the WAL of ``db_path`` is absent, empty or whole; else what SQLite will
    not replay: ``{"why", "lost_commits", "lost_frames", "wal_bytes"}``."""
    wal = Path(f"{db_path}-wal")
    try:
        size = wal.stat().st_size
    except FileNotFoundError:
        return None
    if size <= HEADER or size > MAX_CHECKED:
        return None
    data = wal.read_bytes()
    magic, _version, page, _seq, salt1, salt2, c0, c1 = struct.unpack(">8I", data[:HEADER])
    big = magic == MAGIC[1]
    if magic not in MAGIC or page < 512 or page & (page - 1):
        page = _db_page_size(db_path)  # the frames are the database's pages
        frame = FRAME_HEADER + page
        return _report(
            "its header is not a WAL header", data, (size - HEADER) // frame, frame, None, size
        )
    frame = FRAME_HEADER + page
    n_frames = (size - HEADER) // frame
    if _checksum(data[:24], 0, 0, big) != (c0, c1):
        return _report("its header's checksum does not match", data, n_frames, frame, None, size)
    s = (c0, c1)
    for k in range(n_frames):
        at = HEADER + k * frame
        _pg, _commit, f1, f2, fc0, fc1 = struct.unpack(">6I", data[at : at + FRAME_HEADER])
        if (f1, f2) == (salt1, salt2):  # the salts first: no checksum of another generation
            s = _checksum(data[at : at + 8] + data[at + FRAME_HEADER : at + frame], *s, big)
        if (f1, f2) != (salt1, salt2) or s != (fc0, fc1):
            why = f"frame {k + 1} breaks the chain"
            return _report(why, data, n_frames, frame, (salt1, salt2), size, k)
    return None


def _db_page_size(db_path: Path) -> int:
    """The page size in the database file's header (bytes 16-17; 1 means 65536)."""
    try:
        with open(db_path, "rb") as f:
            raw = f.read(18)[16:18]
    except FileNotFoundError:
        return 4096
    size = int.from_bytes(raw, "big") if len(raw) == 2 else 4096
    return 65536 if size == 1 else size or 4096


def _report(why, data, n_frames, frame, salts, size, first_bad=0) -> dict[str, Any] | None:
    """The commit frames from ``first_bad`` on that SQLite will drop (of the current salts;
    with a damaged header, any frame that looks like a commit)."""
    lost = commits = 0
    for k in range(first_bad, n_frames):
        at = HEADER + k * frame
        _pg, commit, f1, f2 = struct.unpack(">4I", data[at : at + 16])
        if salts is None or (f1, f2) == salts:
            lost += 1
            commits += commit != 0
    if not commits:
        return None  # leftovers of an earlier generation, or a transaction never committed
    return {
        "why": f"the write-ahead log is damaged: {why}",
        "lost_commits": commits,
        "lost_frames": lost,
        "wal_bytes": size,
    }
