"""Stored text has a bound (issue 43 item 6): a run's warnings, a job's error detail and
message, each list cut with a count of what was left out."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import joint_series
from mcap.writer import CompressionType, Writer

from prepare.errors import BadSamples, bounded
from prepare.ingest import encode, ingest_file
from prepare.jobs import IngestParams, enqueue, get_job, run_worker
from prepare.robot import JOINTS


def _first_message_names(path, extra: list[str], n: int = 200):
    """A JointState MCAP whose first message also names ``extra`` joints no robot has."""
    t, pos, vel, eff = joint_series(n, seed=0)
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(
            "sensor_msgs/msg/JointState", "ros2msg", encode._schema_text("cdr").encode()
        )
        cid = w.register_channel("/joint_states", "cdr", sid)
        for i, stamp in enumerate(t.tolist()):
            names = list(JOINTS) + (extra if i == 0 else [])
            pad = [0.0] * (len(names) - 12)
            data = encode.joint_state_cdr(
                stamp, names, [*pos[i], *pad], [*vel[i], *pad], [*eff[i], *pad]
            )
            w.add_message(cid, log_time=stamp, publish_time=stamp, data=data, sequence=i)
        w.finish()
    return path


@pytest.mark.parametrize(
    "extra",
    [
        [f"name{k}" for k in range(50_000)],  # many names (the file had 1M)
        # a few huge ones, random so that they do not compress past the inflation cap
        [np.random.default_rng(k).bytes(50_000).hex() for k in range(30)],
    ],
    ids=["many names", "long names"],
)
def test_a_runs_warnings_are_bounded_however_many_names_it_ignores(
    db, settings, tmp_path, client, extra
):
    run = ingest_file(db, settings, _first_message_names(tmp_path / "m.mcap", extra)).run
    warning = next(w for w in run.warnings if "ignored joints" in w)
    assert len(json.dumps(run.warnings)) < 5_000
    assert "more" in warning or "cut" in warning  # says what was left out
    assert len(client.get("/api/runs").content) < 20_000  # every user's runs list


def test_a_job_error_of_a_huge_header_without_time_is_bounded(db, settings, tmp_path, client):
    path = tmp_path / "wide.csv"
    names = ["a", "b"] + [f"j{k}" + "x" * 50_000 for k in range(58)]  # no time column
    path.write_text(",".join(names) + "\n" + ",".join("0" * 60) + "\n")
    job = enqueue(db, IngestParams(path=str(path), bytes=path.stat().st_size))
    run_worker(settings, once=True)
    err = get_job(db, job)["error"]
    assert err["code"] == "bad_samples" and len(json.dumps(err)) < 20_000
    polled = client.get("/api/jobs", params={"limit": 20})
    assert polled.status_code == 200 and len(polled.content) < 40_000


def test_bounded_cuts_and_counts():
    assert bounded(list(range(60)))[-1] == "... and 10 more" and len(bounded(list(range(60)))) == 51
    assert (
        bounded("x" * 3000).endswith("(3000 characters, cut)") and len(bounded("x" * 3000)) < 2100
    )
    big = bounded({f"k{i}": ["y" * 5000] * 100 for i in range(100)})
    assert big["..."] == "and 50 more" and len(big) == 51
    assert bounded({"a": 1, "b": [1, 2]}) == {"a": 1, "b": [1, 2]}  # small ones unchanged


def test_an_error_keeps_its_detail_bounded():
    exc = BadSamples("no time column", columns=["c" * 10_000] * 2_000_000)
    assert len(json.dumps(exc.to_dict())) < 200_000
    assert exc.detail["columns"][-1] == "... and 1999950 more"
