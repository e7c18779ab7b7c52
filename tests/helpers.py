"""Constants and seeded data makers shared by the tests (importable, unlike conftest)."""

from __future__ import annotations

import sqlite3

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


# A careful annotator's precision (assumed, not measured on people): slips closer than this
# look like one slide at replay speed and get one span, and each end lands within this of
# the truth (the page snaps [ and ] to the slip line's crossings, a tick of 60 ms apart)
MERGE_NS = 200_000_000
JITTER_NS = 40_000_000
MIN_SPAN_NS = 30_000_000  # prepare.review._spans: a slip lasts at least 30 ms


def label_from_truth(
    db, run_id: int, truth_path, *, per_slip: bool = False, seed: int = 0
) -> dict[str, int]:
    """Label every active item of a run from the simulator's ground truth, as a final
    ("import") label: a slip, else no slip. The slip is one span from the first true slip
    inside the item to the last; with ``per_slip``, as the review page asks, one span per
    slip (slips within MERGE_NS merged, each end off by up to JITTER_NS, seeded)."""
    from prepare.detect import events
    from prepare.review import LabelIn, SpanIn, submit
    from prepare.simulate import load_truth

    truth = load_truth(truth_path)
    slips = events(truth["stamp_ns"], truth["slip"])
    rng = np.random.default_rng([seed, run_id])
    counts = {"slip": 0, "no_slip": 0}
    # read whole first: a read left open over the writes below would hold a snapshot that
    # another process's commit makes stale, and SQLite then refuses the write outright
    for it in list(
        db.query("SELECT id, start_ns, end_ns FROM items WHERE run_id = ? AND active = 1", [run_id])
    ):
        lo, hi = it["start_ns"] - 900_000_000, it["end_ns"] + 900_000_000
        inside = [
            _at_least(max(a, lo), min(b + 1, hi), lo, hi)
            for a, b in slips
            if a < it["end_ns"] and b + 1 > it["start_ns"]
        ]
        if not inside:
            label = LabelIn("no_slip", item_id=it["id"])
        elif per_slip:
            spans = [SpanIn(onset_ns=a, offset_ns=b) for a, b in _careful(inside, rng, lo, hi)]
            label = LabelIn("slip", item_id=it["id"], spans=tuple(spans))
        else:
            label = LabelIn(
                "slip", item_id=it["id"], onset_ns=inside[0][0], offset_ns=inside[-1][1]
            )
        submit(db, label, annotator="truth", role="import")
        counts[label.verdict] += 1
    return counts


def _at_least(a: int, b: int, lo: int, hi: int) -> tuple[int, int]:
    """``[a, b)`` widened to the slip definition's 30 ms (a slip of one logged sample is
    ``[t, t + 1)`` in the truth), inside ``[lo, hi)``."""
    short = MIN_SPAN_NS - (b - a)
    if short <= 0:
        return a, b
    b = min(hi, b + short)
    return max(lo, b - MIN_SPAN_NS), b


def _careful(slips: list[tuple[int, int]], rng, lo: int, hi: int) -> list[tuple[int, int]]:
    """A careful annotator's spans of sorted slips ``[a, b)``: near ones merged, ends off by
    up to JITTER_NS, kept inside ``[lo, hi)`` and apart (the merge gap is wider than two
    jitters, so moved ends never cross)."""
    merged: list[list[int]] = []
    for a, b in slips:
        if merged and a - merged[-1][1] < MERGE_NS:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    out = []
    for a, b in merged:
        da, db_ = rng.integers(-JITTER_NS, JITTER_NS + 1, 2)
        a2, b2 = max(lo, a + int(da)), min(hi, b + int(db_))
        out.append(_at_least(*((a2, b2) if b2 > a2 else (a, b)), lo, hi))
    return out


def token(settings, role: str = "lead", username: str | None = None) -> str:
    """An API token of a user with ``role`` in the settings' database (created if needed)."""
    from prepare import auth
    from prepare.db import connect

    db = connect(settings, migrate=True)
    try:
        name = username or f"test-{role}"
        try:
            user = auth.get_user(db, name)
        except Exception:
            user, _ = auth.create_user(db, name, role, password="test password 12")
        return auth.new_token(db, user["id"], "test")[1]
    finally:
        db.close()


LOCAL = "http://127.0.0.1:8000"  # a name and port the default Host allow-list accepts


def local_client(app, **kw):
    """A TestClient as a browser on this machine sees the app: a loopback Host and client."""
    from fastapi.testclient import TestClient

    return TestClient(
        app, base_url=kw.pop("base_url", LOCAL), client=kw.pop("client", ("127.0.0.1", 50000)), **kw
    )


def as_user(settings, role: str, name: str):
    """A TestClient of a fresh app with the API token of ``name`` (made with ``role``)."""
    from prepare.api import create_app

    app = create_app(settings)
    return local_client(app, headers={"Authorization": f"Bearer {token(settings, role, name)}"})


def legacy_run(db, run_id: int = 1, robot_model: str = "menagerie") -> int:
    """A run row as the schema before 0015 had it (no robot); its id."""
    db.execute(
        "INSERT INTO runs (id, sha256, file_name, format, samples, start_ns, end_ns, "
        "duration_ns, model_clock_ns, model_samples, signals_present, signals_derived, "
        "created_at, robot_model) VALUES (?, ?, 'a.mcap', 'mcap', 1, 0, 10, 10, 60000000, 1, "
        "'[]', '[]', 'now', ?)",
        [run_id, f"sha{run_id}", robot_model],
    )
    return run_id


def database_at(settings, tmp_path, version: int):
    """A database migrated up to ``version`` only (to test the migrations after it)."""
    import shutil

    from prepare.db import apply_migrations, connect
    from prepare.settings import REPO_ROOT

    old = tmp_path / f"schema-{version:04d}"
    old.mkdir()
    for f in sorted((REPO_ROOT / "schema").glob("*.sql")):
        if int(f.name[:4]) <= version:
            shutil.copy(f, old / f.name)
    db = connect(settings)
    apply_migrations(db, old)
    return db


def crashed_wal(settings, out, rows: int, *, restart_after: int | None = None) -> None:
    """In ``out``, a database and its WAL as a SIGKILL leaves them: ``rows`` audit entries
    committed one by one into the WAL of ``settings``' database (no checkpoint), copied
    while the writer is still open. With ``restart_after``, a checkpoint restarts the WAL
    after that many rows (later frames are then of a new generation, over the earlier
    one's leftovers)."""
    import shutil
    import sqlite3

    from prepare.db import connect

    connect(settings, migrate=True).close()
    conn = sqlite3.connect(settings.db_path, isolation_level=None)
    conn.execute("PRAGMA wal_autocheckpoint = 0")
    for k in range(rows):
        if k == restart_after:
            conn.execute("PRAGMA wal_checkpoint(RESTART)")
        conn.execute(
            "INSERT INTO audit_log (at, actor, action, target, detail) VALUES "
            "('now', 'w', 'label', ?, '{}')",
            [str(k) * 300],
        )
    out.mkdir(parents=True)
    for name in ("annotations.db", "annotations.db-wal"):
        shutil.copy(settings.data_dir / name, out / name)
    conn.close()


def damage_wal(data_dir, where: str) -> bytes:
    """4 KB of garbage in the middle of the WAL, or a garbled header; the new bytes."""
    wal = data_dir / "annotations.db-wal"
    data = bytearray(wal.read_bytes())
    at, n = (len(data) // 2, 4096) if where == "middle" else (8, 8)
    data[at : at + n] = b"\xa5" * n
    wal.write_bytes(bytes(data))
    return bytes(data)


def damage_page_of(settings, table: str) -> int:
    """Overwrite the first 16 bytes of ``table``'s root page with 0xFF, as the probe did
    after a SIGKILL; its page number."""
    conn = sqlite3.connect(settings.db_path)
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    page = conn.execute("SELECT rootpage FROM sqlite_master WHERE name = ?", [table]).fetchone()[0]
    size = conn.execute("PRAGMA page_size").fetchone()[0]
    conn.close()
    with open(settings.db_path, "r+b") as f:
        f.seek((page - 1) * size)
        f.write(b"\xff" * 16)
    return page


def many_labels(settings, n: int, *, items: int = 500, seed: int = 0) -> int:
    """A database of ``n`` labels in force on a 30-minute run with ``items`` 1 s items, as
    a large label import leaves it: half on items (from 20 annotators or imports), half on
    ranges of 1-4 s elsewhere, a third of them slips with a span each. The run's id."""
    import random

    from prepare.db import connect
    from prepare.detect import _store
    from prepare.ingest import ingest_file
    from prepare.ingest.encode import write_joint_state_mcap
    from prepare.robot import JOINTS

    db = connect(settings, migrate=True)
    t, pos, vel, eff = joint_series(90_000, seed=seed)
    log = settings.data_dir / "many.mcap"
    write_joint_state_mcap(log, t, list(JOINTS), pos, vel, eff)
    run = ingest_file(db, settings, log).run
    s = 1_000_000_000
    ranges = [(run.start_ns + k * 3 * s, run.start_ns + k * 3 * s + s, 1.0) for k in range(items)]
    _store(db, run.id, "manual", {}, 90_000, 30_000, ranges)
    rng = random.Random(seed)
    insert = (
        "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, onset_ns, offset_ns, "
        "annotator, role, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, '2026-12-01T00:00:00Z')"
    )
    db.execute("BEGIN")
    rows = []
    for k in range(n):
        if rng.random() < 0.5:
            a = ranges[rng.randrange(items)][0]
            b = a + s
        else:
            a = run.start_ns + rng.randrange(1700) * s + rng.randrange(s)
            b = a + rng.randrange(1, 5) * s
        verdict = rng.choice(["slip", "no_slip", "no_slip", "unsure"])
        role = "import" if rng.random() < 0.6 else "annotator"
        who = f"ann{rng.randrange(20)}" if role == "annotator" else f"import{k}"
        onset, offset = (a, a + 100_000_000) if verdict == "slip" else (None, None)
        rows.append((run.id, a, b, verdict, onset, offset, who, role))
        if len(rows) == 20_000 or k == n - 1:
            db.conn.executemany(insert, rows)
            rows = []
    db.execute(
        "INSERT INTO label_spans (event_id, onset_ns, offset_ns, legs) "
        "SELECT id, onset_ns, offset_ns, '[]' FROM label_events WHERE verdict = 'slip'"
    )
    db.execute("COMMIT")
    db.close()
    return run.id


def wait_for(check, timeout: float = 30.0) -> bool:
    """Whether ``check()`` became true within ``timeout`` seconds, looking every 50 ms."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.05)
    return False


def free_port() -> int:
    """A free TCP port on loopback."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(data_dir, log, *args: str, **env: str):
    """``prepare serve *args`` over ``data_dir`` on a free loopback port, its output to
    ``log`` (a pipe nobody reads would stall a chatty server); yields the base URL and stops
    the server's whole process group after (its worker too, which would otherwise finish its
    job as an orphan and slow the tests after it)."""
    import os
    import subprocess
    import sys
    import time
    import urllib.request

    port = free_port()
    env = {**os.environ, "PREPARE_DATA_DIR": str(data_dir), "PREPARE_PORT": str(port), **env}
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "prepare", "serve", *args],
            env=env,
            stdout=out,
            stderr=out,
            start_new_session=True,
        )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    try:
        while True:
            try:
                urllib.request.urlopen(url + "/api/health", timeout=1)
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    said = open(log, errors="replace").read()
                    raise RuntimeError(f"prepare serve did not start:\n{said}") from None
                time.sleep(0.1)
        yield url
    finally:
        _stop_group(proc)


def _stop_group(proc) -> None:
    import contextlib
    import os
    import signal
    import subprocess

    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        pass
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # what is left: a worker still in a job
    proc.wait()


# For a measuring script run in a child process: its peak resident memory so far [MB].
# VmHWM, this process image's own: ru_maxrss would also count the forking parent's (pytest,
# often larger than the work measured), which Linux carries across exec.
PEAK_MB = """
def peak_mb():
    line = [x for x in open("/proc/self/status") if x.startswith("VmHWM:")][0]
    return int(line.split()[1]) / 1024
"""
