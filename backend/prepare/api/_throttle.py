"""Failed log-ins slow down whoever guesses, without locking out the people they guess at.

Every password check (a log-in, the old password of a password change) first *reserves* a
failure on its keys under one lock, before any hashing, so that concurrent requests cannot
buy more guesses than the limits allow; a success gives the reservation back. A key with
its limit of failures within :data:`WINDOW_S` is locked; each further failure doubles the
lock. A locked key answers 429 with ``Retry-After``, and no password is checked.

The keys and their limits (OWASP's "device cookies" scheme):

* the user name from this address (:data:`FREE`, 5): one address guessing one password;
* the address (:data:`FREE_CLIENT`): one address spraying names. Behind a proxy without
  ``PREPARE_TRUSTED_PROXIES`` a whole lab shares one address, so this limit is high;
* the user name (:data:`FREE_USER`): many addresses guessing one password;
* a browser that has logged in as that user before shows a *device cookie* (signed with a
  key kept in the data directory) and is judged by that cookie alone (:data:`FREE`), so
  someone guessing a user's password elsewhere does not lock the user out of their own
  browser.

In memory, per process: the app runs one API process (a restart forgets, which is as strict
as the window is long; the audit log keeps every failure).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import math
import os
import secrets
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from prepare.errors import TooManyAttempts, Unauthorized

FREE = 5
FREE_CLIENT = 30
FREE_USER = 30
WINDOW_S = 15 * 60
FIRST_LOCK_S = 30.0
MAX_KEYS = 10_000  # past this many remembered keys, forget the ones out of the window
DEVICE_COOKIE = "prepare_device"
DEVICE_S = 365 * 86_400


class LoginThrottle:
    def __init__(self, clock=time.monotonic, key_file: Path | None = None) -> None:
        self._fails: dict[str, list[float]] = {}
        self._lock = threading.Lock()
        self._clock = clock
        self._secret = _device_secret(key_file)

    def _recent(self, key: str, now: float) -> list[float]:
        kept = [t for t in self._fails.get(key, []) if now - t < WINDOW_S]
        if kept:
            self._fails[key] = kept
        else:
            self._fails.pop(key, None)
        return kept

    def _wait(self, key: str, free: int, now: float) -> float:
        fails = self._recent(key, now)
        if len(fails) < free:
            return 0.0
        return max(0.0, fails[-1] + FIRST_LOCK_S * 2 ** (len(fails) - free) - now)

    def wait_s(self, key: str, free: int = FREE) -> float:
        """Seconds until ``key`` may try again (0: now)."""
        with self._lock:
            return self._wait(key, free, self._clock())

    def keys(self, username: str, client: str, device: str | None) -> dict[str, int]:
        """The keys of one password check and their limits (see the module's docstring)."""
        name = username.lower()
        if device is not None and self.device_ok(device, name):
            return {f"device:{device}": FREE}
        return {
            f"pair:{name}|{client}": FREE,
            f"client:{client}": FREE_CLIENT,
            f"user:{name}": FREE_USER,
        }

    @contextlib.contextmanager
    def attempt(self, keys: dict[str, int]) -> Iterator[None]:
        """Reserve one failure on every key, or raise 429 when one is locked; the body
        checks the password. Only an Unauthorized from it keeps the failure: anything
        else (a right password, a weak new one) gives the reservation back."""
        with self._lock:
            now = self._clock()
            wait = max(self._wait(k, free, now) for k, free in keys.items())
            if wait <= 0:
                self._trim(now)
                for k in keys:
                    self._fails.setdefault(k, []).append(now)
        if wait > 0:
            retry = math.ceil(wait)
            raise TooManyAttempts(
                f"too many failed log-ins: try again in {retry} s", retry_after=retry
            )
        try:
            yield
        except Unauthorized:
            raise
        except BaseException:
            self._give_back(keys, now)
            raise
        self._give_back(keys, now)

    def _give_back(self, keys: dict[str, int], now: float) -> None:
        with self._lock:
            for k in keys:
                fails = self._fails.get(k, [])
                if now in fails:
                    fails.remove(now)
                if not fails or k.startswith(("pair:", "device:")):
                    self._fails.pop(k, None)  # the right password clears its own guesses

    def _trim(self, now: float) -> None:
        if len(self._fails) > MAX_KEYS:  # a spray of made-up names must not grow it
            for k in list(self._fails):
                self._recent(k, now)

    def new_device(self, username: str) -> str:
        """A device cookie's value for a browser that just logged in as ``username``."""
        nonce = secrets.token_urlsafe(12)
        return f"{nonce}.{self._sign(nonce, username.lower())}"

    def device_ok(self, value: str, username: str) -> bool:
        nonce, _, sig = value.partition(".")
        return bool(nonce) and hmac.compare_digest(sig, self._sign(nonce, username.lower()))

    def _sign(self, nonce: str, name: str) -> str:
        return hmac.new(self._secret, f"{nonce}:{name}".encode(), hashlib.sha256).hexdigest()[:32]


def _device_secret(path: Path | None) -> bytes:
    """The device cookies' signing key: kept in ``path`` (created 0600) so that a restart
    keeps the browsers trusted; a process-local one without a path."""
    if path is None:
        return secrets.token_bytes(32)
    with contextlib.suppress(FileNotFoundError):
        return bytes.fromhex(path.read_text().strip())
    key = secrets.token_bytes(32)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process wrote it first
        return bytes.fromhex(path.read_text().strip())
    with os.fdopen(fd, "w") as f:
        f.write(key.hex())
    return key
