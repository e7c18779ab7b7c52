"""Shared fixtures: a fresh data folder and database per test, tiny seeded logs made by code."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from prepare.db import connect
from prepare.ingest.encode import write_joint_state_mcap
from prepare.robot import JOINTS
from prepare.settings import Settings

from helpers import SHARED, joint_series

os.environ.setdefault("MENAGERIE_ROOT", str(SHARED / "menagerie"))


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return Settings(data_dir=tmp_path / "data", job_poll_ms=20)


@pytest.fixture
def db(settings: Settings):
    database = connect(settings, migrate=True)
    yield database
    database.close()


@pytest.fixture
def make_mcap(tmp_path: Path):
    """``make_mcap(n=..., encoding=..., names=..., **writer_kwargs) -> Path`` of a JointState log."""
    counter = iter(range(10_000))

    def make(n: int = 500, *, encoding: str = "cdr", names=JOINTS, seed: int = 0,
             velocity: bool = True, effort: bool = True, stamps=None, **kwargs) -> Path:
        t, pos, vel, eff = joint_series(n, seed=seed)
        if stamps is not None:
            t = np.asarray(stamps, np.int64)
        path = tmp_path / f"log{next(counter)}_{encoding}.mcap"
        return write_joint_state_mcap(path, t, list(names), pos, vel if velocity else None,
                                      eff if effort else None, encoding=encoding, **kwargs)
    return make


@pytest.fixture
def worker(settings: Settings, db) -> Iterator[threading.Thread]:
    """A job worker in a thread of the test process, with its own connection."""
    from prepare.jobs import run_worker

    stop = threading.Event()
    thread = threading.Thread(target=run_worker, args=(settings,), kwargs={"stop": stop},
                              daemon=True)
    thread.start()
    yield thread
    stop.set()
    thread.join(timeout=10)


@pytest.fixture
def client(settings: Settings, db):
    from fastapi.testclient import TestClient

    from prepare.api import create_app

    with TestClient(create_app(settings)) as c:
        yield c
