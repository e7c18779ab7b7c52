"""Stats, the work list and the export of a million labels in bounded memory (issue 43
item 2: a 953k-label import made /api/stats a MemoryError at 3.6 GB)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import PEAK_MB, many_labels

MEASURE = (
    PEAK_MB
    + """
import json, sys, time
from pathlib import Path
from prepare.db import connect
from prepare.settings import Settings
settings = Settings(data_dir=sys.argv[1], backup_every_h=0)
db = connect(settings)
idle = peak_mb()
t0 = time.perf_counter()
if sys.argv[2] == "stats":
    from prepare.stats import compute_stats, worklist
    st = compute_stats(db, settings=settings)
    work = worklist(db, st, user="ann1")
    said = {"reviewed": st["overall"]["items_reviewed"], "runs": len(work),
            "conflicts": len(st["conflicts"]), "conflicts_total": st["conflicts_total"]}
else:
    from prepare.review import export
    said = export(db, "csv", Path(sys.argv[1]) / "labels.csv")
peak = peak_mb()
print(json.dumps({**said, "rise_mb": peak - idle, "s": time.perf_counter() - t0}))
"""
)


@pytest.fixture(scope="module")
def million(tmp_path_factory):
    from prepare.settings import Settings

    settings = Settings(data_dir=tmp_path_factory.mktemp("million"), backup_every_h=0)
    many_labels(settings, 1_000_000)
    return settings


def _measure(settings, what: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, str(settings.data_dir), what],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.slow
def test_the_stats_and_work_list_of_a_million_labels_stay_under_500_mb(million):
    got = _measure(million, "stats")
    assert got["reviewed"] == 500 and got["runs"] == 1
    assert got["conflicts"] == 100 < got["conflicts_total"]  # listed within a bound, counted
    assert got["rise_mb"] < 500, got


@pytest.mark.slow
def test_the_export_of_a_million_labels_streams(million):
    got = _measure(million, "export")
    assert got["records"] > 800_000  # every label in force, a row per span
    assert got["rise_mb"] < 300, got  # a page of labels at a time
