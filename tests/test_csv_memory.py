"""A CSV log is read in memory that follows its kept columns, not its size (issue 43 item 4):
a 100 MB file of 12 joints and 1,000 ignored columns once took the worker to 2.6 GB."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from helpers import PEAK_MB

from prepare.robot import JOINTS

MEASURE = (
    PEAK_MB
    + """
import sys
from pathlib import Path
from prepare.db import connect
from prepare.ingest import ingest_file
from prepare.settings import Settings
settings = Settings(data_dir=sys.argv[2], backup_every_h=0)
db = connect(settings, migrate=True)
idle = peak_mb()
run = ingest_file(db, settings, Path(sys.argv[1])).run
peak = peak_mb()
print(run.samples, peak - idle)
"""
)


def _wide_log(path, megabytes: int, ignored: int = 1_000) -> int:
    """12 joint position columns at 50 Hz and ``ignored`` columns no robot uses; its rows."""
    header = ["time", *[f"{j}.position" for j in JOINTS], *[f"aux{k}" for k in range(ignored)]]
    tail = ",0.5" * ignored
    rng = np.random.default_rng(0)
    rows = 0
    with path.open("w") as f:
        f.write(",".join(header) + "\n")
        while f.tell() < megabytes * 1_000_000:
            block = rng.normal(0, 0.3, (1000, 12))
            f.write(
                "".join(
                    f"{(rows + i) * 0.02:.2f}," + ",".join(f"{v:.4f}" for v in row) + tail + "\n"
                    for i, row in enumerate(block)
                )
            )
            rows += 1000
    return rows


def test_a_200_mb_csv_of_1000_ignored_columns_raises_the_worker_under_300_mb(tmp_path):
    path = tmp_path / "wide.csv"
    rows = _wide_log(path, 200)
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, str(path), str(tmp_path / "data")],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    samples, rise_mb = out.stdout.split()[-2:]
    assert int(samples) == rows
    rise_mb = float(rise_mb)
    # the csv module's row by row, the kept columns only: about 40 MB here
    assert rise_mb < 300, f"peak RSS rose {rise_mb:.0f} MB over idle on a 200 MB CSV"
