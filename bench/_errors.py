"""Where a slip model's errors are, from the simulator's truth file: each false alarm on the
unseen logs by what the robot was doing, each missed slip by its length (the friction table
is bench/train.py's own). The truth file records contacts, slide speeds, falls and the base's
pose; it does not record pushes, so no alarm can be put down to one (said in the table)."""

from __future__ import annotations

import numpy as np

SLIP_MPS = 0.15
NEAR_NS = 100_000_000  # a contact change this close to an alarm's start is its step
TILT_RAD = np.deg2rad(6.0)  # the base this tilted: on a slope or a step
CAUSES = (
    "a fall or its recovery",
    "a slide under the slip definition",
    "touchdown or toe-off",
    "a slope or a step",
    "none of these",
)
LENGTH_BINS_MS = (0, 50, 100, 200, 10_000)


def _tilt(quat: np.ndarray) -> np.ndarray:
    """The base's tilt from upright [rad] from (w, x, y, z) quaternions."""
    _, x, y, _ = quat.T
    up_z = 1 - 2 * (x * x + y * y)  # the body z axis' world z component
    return np.arccos(np.clip(up_z, -1, 1))


def cause(truth, a_ns: int, b_ns: int) -> str:
    """What was happening in [a_ns, b_ns), by the first of CAUSES that applies."""
    stamp = np.asarray(truth["stamp_ns"])
    lo, hi = np.searchsorted(stamp, [a_ns - 1_000_000_000, b_ns + 1_000_000_000])
    if np.asarray(truth["fall"])[lo:hi].any():
        return CAUSES[0]
    i, j = np.searchsorted(stamp, [a_ns, b_ns])
    j = max(j, i + 1)
    speed = np.asarray(truth["foot_slip_speed"])[i:j]
    contact = np.asarray(truth["foot_contact"], bool)[i:j]
    if (np.where(contact, speed, 0) > SLIP_MPS).any():  # over the line, too short a slip
        return CAUSES[1]
    k0, k1 = np.searchsorted(stamp, [a_ns - NEAR_NS, a_ns + NEAR_NS])
    if (np.diff(np.asarray(truth["foot_contact"], np.int8)[k0 : k1 + 1], axis=0) != 0).any():
        return CAUSES[2]
    if (_tilt(np.asarray(truth["base_pose"])[i:j, 3:7]) > TILT_RAD).any():
        return CAUSES[3]
    return CAUSES[4]


def false_alarm_causes(alarms: list[tuple[object, int, int]]) -> dict[str, int]:
    """{cause: count} over (truth, start_ns, end_ns) of each false alarm."""
    out = dict.fromkeys(CAUSES, 0)
    for truth, a, b in alarms:
        out[cause(truth, a, b)] += 1
    out["a push (not in the truth file: cannot be told)"] = 0
    return out


def missed_by_length(lengths_ms: np.ndarray, caught: np.ndarray) -> dict[str, str]:
    """{"a-b ms": "missed/events"} of slip events binned by their length."""
    out = {}
    for lo, hi in zip(LENGTH_BINS_MS[:-1], LENGTH_BINS_MS[1:]):
        sel = (lengths_ms >= lo) & (lengths_ms < hi)
        out[f"{lo}-{hi} ms"] = f"{int((~caught[sel]).sum())}/{int(sel.sum())}"
    return out


def breakdown(run, tick, y, p, tau: float, look: int, clock: int, by_run: dict) -> dict:
    """The false alarms by cause and the missed slips by length, by the event rule of
    prepare.train._events (``by_run``: run id -> (truth, the run's tick stamps))."""
    from prepare.train._events import ALARM_MAX_NS, _match, segments, split_long

    events = segments(run, tick, y == 1)
    high = np.nan_to_num(p, nan=-1.0) >= tau
    alarms = split_long(segments(run, tick, high), max(1, ALARM_MAX_NS // clock))
    caught, _, useful = _match(events, alarms, look)
    false = []
    for r, a, b in alarms[~useful].tolist():
        truth, t = by_run[r]
        false.append((truth, int(t[a]), int(t[b - 1]) + clock))
    lengths = (events[:, 2] - events[:, 1]) * clock / 1e6
    return {
        "false_alarms": false_alarm_causes(false),
        "missed_by_length": missed_by_length(lengths, caught),
    }


def base_rate(truths: list, length_ns: int, n: int = 100, seed: int = 0) -> dict[str, int]:
    """{cause: count} over ``n`` random windows of ``length_ns`` per log with no slip near
    them: how often each cause applies anyway, to read the false alarms' table against."""
    rng = np.random.default_rng(seed)
    out = dict.fromkeys(CAUSES, 0)
    for truth in truths:
        stamp, slip = np.asarray(truth["stamp_ns"]), np.asarray(truth["slip"], bool)
        for _ in range(n):
            a = int(rng.integers(stamp[0] + 2e9, stamp[-1] - 2e9))
            i, j = np.searchsorted(stamp, [a - NEAR_NS, a + length_ns + NEAR_NS])
            if not slip[i:j].any():
                out[cause(truth, a, a + length_ns)] += 1
    return out
