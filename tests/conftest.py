"""Shared fixtures: a fresh data folder and database per test, tiny seeded logs made by code."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import SHARED, joint_series

from prepare.db import connect
from prepare.ingest.encode import write_joint_state_mcap
from prepare.robot import JOINTS
from prepare.settings import Settings

os.environ.setdefault("MENAGERIE_ROOT", str(SHARED / "menagerie"))
os.environ.setdefault(
    "PREPARE_BACKUP_EVERY_H", "0"
)  # servers the tests start back up only where a test asks


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return Settings(data_dir=tmp_path / "data", job_poll_ms=20, backup_every_h=0)


@pytest.fixture
def db(settings: Settings):
    database = connect(settings, migrate=True)
    yield database
    database.close()


@pytest.fixture
def make_mcap(tmp_path: Path):
    """``make_mcap(n=..., encoding=..., names=..., **writer_kwargs) -> Path``: a JointState
    log."""
    counter = iter(range(10_000))

    def make(
        n: int = 500,
        *,
        encoding: str = "cdr",
        names=JOINTS,
        seed: int = 0,
        velocity: bool = True,
        effort: bool = True,
        stamps=None,
        **kwargs,
    ) -> Path:
        t, pos, vel, eff = joint_series(n, seed=seed)
        if stamps is not None:
            t = np.asarray(stamps, np.int64)
        path = tmp_path / f"log{next(counter)}_{encoding}.mcap"
        return write_joint_state_mcap(
            path,
            t,
            list(names),
            pos,
            vel if velocity else None,
            eff if effort else None,
            encoding=encoding,
            **kwargs,
        )

    return make


@pytest.fixture
def worker(settings: Settings, db) -> Iterator[threading.Thread]:
    """A job worker in a thread of the test process, with its own connection."""
    from prepare.jobs import run_worker

    stop = threading.Event()
    thread = threading.Thread(
        target=run_worker, args=(settings,), kwargs={"stop": stop}, daemon=True
    )
    thread.start()
    yield thread
    stop.set()
    thread.join(timeout=10)


@pytest.fixture
def client(settings: Settings, db, token_for):
    """The API as a lead with an API token (a lead may act for any annotator)."""
    from helpers import local_client

    from prepare.api import create_app

    with local_client(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {token_for('lead')}"
        yield c


@pytest.fixture
def token_for(settings: Settings):
    """``token_for(role, username=None) -> str``: an API token of a user with that role."""
    from helpers import token

    return lambda role, username=None: token(settings, role, username)


@pytest.fixture(scope="session")
def labelled_template(tmp_path_factory) -> Path:
    """A data folder holding one simulated 3-minute walk on ice, detected and labelled from
    its ground truth (made once per session; copy it with ``labelled``)."""
    from helpers import label_from_truth

    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue
    from prepare.simulate import simulate

    root = tmp_path_factory.mktemp("labelled")
    s = Settings(data_dir=root / "data")
    database = connect(s, migrate=True)
    # noisy odometry, not a draw: the risk map and deployment tests need the base's path
    log = simulate(minutes=3, seed=31, out_dir=root, terrain="ice", jobs=2, odometry="noisy")
    run = ingest_file(database, s, log.mcap, site="ice hall").run
    detect_and_queue(database, s, run.id)
    label_from_truth(database, run.id, log.truth)
    database.close()
    return root / "data"


def _private_copy(template: Path, settings: Settings):
    import shutil

    shutil.copytree(template, settings.data_dir)
    database = connect(settings, migrate=True)
    yield settings, database
    database.close()


@pytest.fixture
def labelled(labelled_template: Path, settings: Settings):
    """(settings, db) of a private copy of the labelled template."""
    yield from _private_copy(labelled_template, settings)


@pytest.fixture(scope="session")
def model_template(labelled_template: Path, tmp_path_factory) -> Path:
    """The labelled template plus one registered fast model (m0001, active)."""
    import shutil

    from prepare import models
    from prepare.train import train_model

    root = tmp_path_factory.mktemp("with_model") / "data"
    shutil.copytree(labelled_template, root)
    s = Settings(data_dir=root)
    database = connect(s, migrate=True)
    result = train_model(
        database,
        s,
        preset="fast",
        grid={"hgb__max_iter": [100], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]},
    )
    models.register(database, s, result, history_ms=3600, lookahead_ms=0)
    database.close()
    return root


@pytest.fixture
def with_model(model_template: Path, settings: Settings):
    """(settings, db) of a private copy of ``model_template``."""
    yield from _private_copy(model_template, settings)


@pytest.fixture
def items_run(db):
    """A run with two review items: item 1 on [0, 1 s), item 2 on [2 s, 3 s)."""
    from prepare.db import utcnow

    cur = db.execute(
        "INSERT INTO runs (sha256, file_name, format, samples, start_ns, end_ns, "
        "duration_ns, model_clock_ns, model_samples, signals_present, "
        "signals_derived, created_at) VALUES ('x', 'a.mcap', 'mcap', 2, 0, "
        "10000000000, 10000000000, 60000000, 2, '[]', '[]', ?)",
        [utcnow()],
    )
    run = int(cur.lastrowid)
    det = db.execute(
        "INSERT INTO detections (run_id, detector, params, frames, "
        "frames_in_items, created_at) VALUES (?, 'stance', '{}', 160, 32, ?)",
        [run, utcnow()],
    ).lastrowid
    for k in range(2):
        db.execute(
            "INSERT INTO items (detection_id, run_id, start_ns, end_ns, score, kind, "
            "rank_random) VALUES (?, ?, ?, ?, 1.0, 'anomaly', 0.5)",
            [det, run, 2 * k * 10**9, (2 * k + 1) * 10**9],
        )
    return run


BROWSER_TESTS = Path(__file__).parent / "browser"


# fixtures that simulate, label or train for tens of seconds (once per module or session):
# a test that needs one, directly or through another fixture, is slow whatever its own time
SLOW_FIXTURES = frozenset(
    {
        "labelled_template",
        "model_template",
        "trained",
        "exported",
        "mixed_log",
        "ice_log",
        "noisy",
        "forest",
        "log",
    }
)


# modules that build something big at import (schemathesis reads the app's whole schema to
# parametrize its tests): marked slow, and not even collected when -m leaves slow out
SLOW_MODULES = frozenset({"test_fuzz_api.py"})


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    """With ``-m "not slow and not browser"`` (./dev check) the slow modules and the browser
    folder are not imported at all: collecting them cost more than their tests' run."""
    expr = config.getoption("markexpr") or ""
    if not expr:
        return None
    from _pytest.mark.expression import Expression  # what -m itself evaluates

    selects = Expression.compile(expr).evaluate
    if collection_path.name in SLOW_MODULES and not selects(lambda mark, **_: mark == "slow"):
        return True
    in_browser = collection_path == BROWSER_TESTS or BROWSER_TESTS in collection_path.parents
    if in_browser and not selects(lambda mark, **_: mark == "browser"):
        return True
    return None


def pytest_collection_modifyitems(config, items) -> None:
    """Every test under tests/browser/ drives Chromium: mark it ``browser``; a test that
    needs an expensive fixture is ``slow``. ./dev check skips both."""
    for item in items:
        if BROWSER_TESTS in Path(item.fspath).parents:
            item.add_marker(pytest.mark.browser)
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
