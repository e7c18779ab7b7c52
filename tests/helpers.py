"""Constants and seeded data makers shared by the tests (importable, unlike conftest)."""

from __future__ import annotations

import numpy as np

from prepare.settings import REPO_ROOT

SHARED = REPO_ROOT.parent / "shared"
REALDATA = SHARED / "realdata"
T0_NS = 1_700_000_000_000_000_000


def joint_series(n: int, *, seed: int = 0, period_ns: int = 20_000_000):
    """Seeded smooth joint trajectories: stamps (n,), position, velocity, effort (n, 12)."""
    rng = np.random.default_rng(seed)
    t = T0_NS + np.arange(n, dtype=np.int64) * period_ns
    s = (t - T0_NS) / 1e9
    phase = rng.uniform(0, 2 * np.pi, 12)
    pos = 0.3 * np.sin(2 * np.pi * 1.5 * s[:, None] + phase)
    vel = 0.3 * 2 * np.pi * 1.5 * np.cos(2 * np.pi * 1.5 * s[:, None] + phase)
    eff = rng.normal(0, 5, (n, 12))
    return t, pos, vel, eff
