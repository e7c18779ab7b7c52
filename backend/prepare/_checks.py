"""Password checks on a pool of their own, bounded, apart from the requests' threads.

100 log-ins with made-up names from 100 addresses were once 100 argon2 hashes queued on 2
slots inside the request threads: health took 28 s meanwhile. Here a check runs on
:data:`WORKERS` threads of its own with at most :data:`QUEUE` waiting; past that a check is
refused at once (429 with Retry-After). A name no user has costs no CPU: the caller waits
as long as a real check takes (measured here), off the pool, so its answer still comes in
the same time. An argon2 failure of its own (no memory for the hash) is the server's, not
the user's: :class:`~prepare.errors.Unavailable`, never a wrong password.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

from prepare.errors import TooManyRequests

T = TypeVar("T")
WORKERS = 2  # each argon2 check takes ~50 ms of a core and 64 MiB
QUEUE = 16  # checks waiting beyond the running ones; past them: 429
RETRY_AFTER_S = 2

_pool = ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="password-check")
_slots = threading.BoundedSemaphore(WORKERS + QUEUE)
_took: list[float] = []  # the last real checks' durations
_lock = threading.Lock()


def submit(check: Callable[[], T]) -> Future[T]:
    """Run ``check`` (an argon2 hash or verify) on the pool; TooManyRequests when the pool
    and its queue are full."""
    if not _slots.acquire(blocking=False):
        raise TooManyRequests(
            f"too many password checks at once; try again in {RETRY_AFTER_S} s",
            retry_after=RETRY_AFTER_S,
        )

    def timed() -> T:
        began = time.perf_counter()
        try:
            return check()
        finally:
            with _lock:
                _took.append(time.perf_counter() - began)
                del _took[:-20]

    future = _pool.submit(timed)
    future.add_done_callback(lambda _f: _slots.release())
    return future


def typical_s(calibrate: Callable[[], object]) -> float:
    """How long a real check takes here: the median of the last ones, or one measured with
    ``calibrate`` (a hash) the first time."""
    with _lock:
        seen = sorted(_took)
    if not seen:
        submit(calibrate).result()
        with _lock:
            seen = sorted(_took)
    return seen[len(seen) // 2]
