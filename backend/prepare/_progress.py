"""Progress of long CLI work on stderr: a bar on a terminal, plain lines otherwise.

Hand-written (a dozen lines) rather than ``tqdm`` or ``rich``: the work reports
``(fraction, stage)`` pairs, not iterations, and the plain form must be one line per
stage for logs and CI.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

WIDTH = 28


class Progress:
    """``Progress("job 2")(0.4, "grid search: fold 2 of 5")``; call :meth:`close` at the end.
    Nothing shows before ``delay_s`` (a quick file, or an error, stays quiet)."""

    def __init__(self, label: str, stream: TextIO | None = None, *, delay_s: float = 0.0) -> None:
        self.label, self.stream, self.delay_s = label, stream or sys.stderr, delay_s
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0, self.last = time.monotonic(), ""

    def __call__(self, fraction: float, stage: str) -> None:
        elapsed = time.monotonic() - self.t0
        if elapsed < self.delay_s:
            return
        f = min(max(float(fraction), 0.0), 1.0)
        if self.tty:
            bar = "#" * int(WIDTH * f)
            self.stream.write(
                f"\r{self.label} [{bar:<{WIDTH}}] {f:4.0%} {elapsed:5.0f} s {stage[:70]:<70}"
            )
        elif stage != self.last:
            self.stream.write(f"{self.label}: {f:.0%} {stage} ({elapsed:.0f} s)\n")
        self.last = stage
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.last is not None:
            self.stream.write("\n")
            self.stream.flush()
