"""Failed log-ins slow down whoever guesses: per user name and per client address.

After :data:`FREE` failures within :data:`WINDOW_S` a key is locked; each further failure
doubles the lock. A locked key answers 429 with ``Retry-After`` and no password is checked.
In memory, per process: the app runs one API process (a restart forgets, which is as strict
as the window is long; the audit log keeps every failure).
"""

from __future__ import annotations

import math
import threading
import time

from prepare.errors import TooManyAttempts

FREE = 5
WINDOW_S = 15 * 60
FIRST_LOCK_S = 30.0
MAX_KEYS = 10_000  # past this many remembered keys, forget the ones out of the window


class LoginThrottle:
    def __init__(self, clock=time.monotonic) -> None:
        self._fails: dict[str, list[float]] = {}
        self._lock = threading.Lock()
        self._clock = clock

    def _recent(self, key: str, now: float) -> list[float]:
        kept = [t for t in self._fails.get(key, []) if now - t < WINDOW_S]
        if kept:
            self._fails[key] = kept
        else:
            self._fails.pop(key, None)
        return kept

    def wait_s(self, key: str) -> float:
        """Seconds until ``key`` may try again (0: now)."""
        with self._lock:
            now = self._clock()
            fails = self._recent(key, now)
            if len(fails) < FREE:
                return 0.0
            until = fails[-1] + FIRST_LOCK_S * 2 ** (len(fails) - FREE)
            return max(0.0, until - now)

    def check(self, *keys: str) -> None:
        wait = max(self.wait_s(k) for k in keys)
        if wait > 0:
            retry = math.ceil(wait)
            raise TooManyAttempts(
                f"too many failed log-ins: try again in {retry} s", retry_after=retry
            )

    def failed(self, *keys: str) -> None:
        with self._lock:
            now = self._clock()
            if len(self._fails) > MAX_KEYS:  # a spray of made-up names must not grow it
                for k in list(self._fails):
                    self._recent(k, now)
            for k in keys:
                self._recent(k, now)
                self._fails.setdefault(k, []).append(now)

    def succeeded(self, key: str) -> None:
        with self._lock:
            self._fails.pop(key, None)
