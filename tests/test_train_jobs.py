"""Training as jobs: on demand (CLI, API), after enough labels, cancel, sweeps, Dask."""

import json
import time

import numpy as np
import pytest

from prepare import jobs
from prepare.errors import BadRequest
from prepare.jobs import maybe_retrain, train_params

SMALL = {"hgb__max_iter": [60], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]}


def _wait(db, job_id, timeout=300):
    deadline = time.time() + timeout
    while time.time() < deadline:
        job = jobs.get_job(db, job_id)
        if job["status"] in jobs.TERMINAL:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish: {jobs.get_job(db, job_id)}")


@pytest.mark.slow
def test_a_train_job_reports_progress_and_registers_a_model(labelled, worker):
    s, db = labelled
    job = jobs.enqueue(db, train_params(preset="fast", grid=SMALL))
    seen = set()
    while jobs.get_job(db, job)["status"] not in jobs.TERMINAL:
        seen.add(jobs.get_job(db, job)["stage"])
        time.sleep(0.05)
    done = jobs.get_job(db, job)
    assert done["status"] == "done", done
    assert done["result"]["model_id"] == "m0001" and done["result"]["active"]
    # every item of the template is labelled: the active model has nothing left to rank
    assert (
        done["result"]["items_ranked"]
        == db.execute("SELECT COUNT(*) FROM items WHERE p_slip IS NOT NULL").fetchone()[0]
        == 0
    )
    assert any("fold" in st for st in seen), seen
    assert db.execute("SELECT job_id FROM models").fetchone()[0] == job


@pytest.mark.slow
def test_a_train_job_can_be_cancelled(labelled, worker):
    s, db = labelled
    job = jobs.enqueue(db, train_params(preset="fast", grid=SMALL))
    while "fold" not in jobs.get_job(db, job)["stage"]:
        assert jobs.get_job(db, job)["status"] not in jobs.TERMINAL
        time.sleep(0.02)
    jobs.cancel(db, job)
    assert _wait(db, job)["status"] == "cancelled"
    assert db.execute("SELECT COUNT(*) FROM models").fetchone()[0] == 0


def test_enough_labels_queue_one_retraining_job_however_many_arrive(labelled):
    s, db = labelled
    s = s.__class__(**{**s.__dict__, "retrain_after_labels": 5})
    assert maybe_retrain(db, s) is not None  # the template's labels are many
    for _ in range(30):
        assert maybe_retrain(db, s) is None  # a burst joins the queued job
    assert db.execute("SELECT COUNT(*) FROM jobs WHERE kind = 'train'").fetchone()[0] == 1
    db.execute("UPDATE jobs SET status = 'done' WHERE kind = 'train'")
    assert maybe_retrain(db, s) is None  # nothing new since that job's mark
    off = s.__class__(**{**s.__dict__, "retrain_after_labels": 0})
    db.execute(
        "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, annotator, "
        "created_at) SELECT run_id, start_ns, end_ns, 'no_slip', 'x', 'now' FROM "
        "label_events LIMIT 5"
    )
    assert maybe_retrain(db, off) is None
    assert maybe_retrain(db, s) is not None


def test_a_manual_train_joins_the_automatic_one_and_queues_behind_other_parameters(labelled):
    """After a label import queued a retraining, `prepare train` with the same preset,
    history and look-ahead trains once: it joins that job and says so; with another
    look-ahead it queues after it, and its progress names the job it waits for."""
    from prepare.cli._models import _waiting_for
    from prepare.jobs import get_job, queue_training

    s, db = labelled
    s = s.__class__(**{**s.__dict__, "retrain_after_labels": 5})
    auto = maybe_retrain(db, s)
    assert auto is not None
    job, note = queue_training(db, train_params(preset=s.train_preset))
    assert job == auto and note == (
        f"joined job {auto}: an automatic retraining with the same preset, history and "
        "look-ahead is already queued"
    )
    other, note = queue_training(db, train_params(preset=s.train_preset, lookahead_ms=720))
    assert other != auto and note == f"queued after job {auto} (a training with other parameters)"
    db.execute(
        "UPDATE jobs SET status = 'running', progress = 0.4, stage = 'folds' WHERE id = ?", [auto]
    )
    assert queue_training(db, train_params(preset=s.train_preset))[0] == auto  # running: joins
    assert _waiting_for(db, get_job(db, other)) == f"queued behind job {auto} (train, 40% folds)"
    assert db.execute("SELECT COUNT(*) FROM jobs WHERE kind = 'train'").fetchone()[0] == 2


def test_bad_training_parameters_are_refused_up_front():
    with pytest.raises(BadRequest, match="preset"):
        train_params(preset="huge")
    with pytest.raises(BadRequest, match="lookahead_ms"):
        train_params(preset="fast", lookahead_ms=-5)


@pytest.mark.slow
def test_cli_train_waits_and_prints_json(labelled, monkeypatch, capsys):
    from prepare import cli

    s, db = labelled
    monkeypatch.setenv("PREPARE_DATA_DIR", str(s.data_dir))
    real = jobs.train_params
    monkeypatch.setattr(jobs, "train_params", lambda **kw: real(**kw, grid=SMALL))  # quick
    assert cli.main(["train", "--json", "--lookahead-ms", "120"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    # live progress while it ran (a thread runs the job; this one reads its progress row)
    lines = captured.err.splitlines()
    assert any("grid search: candidate 1 of 1, fold" in x for x in lines), lines
    assert lines[0].startswith("job 1: 0%") and len(lines) >= 5 and lines[-1].endswith(" s)")
    assert out["model_id"] == "m0001"
    assert 0 <= out["metrics"]["grouped"]["f"] <= 1
    ev = out["metrics"]["events"]  # per event, per fold and per site
    assert 0 <= ev["f"] <= 1 and len(ev["per_fold"]) == 5 and "ice hall" in ev["per_site"]
    assert cli.main(["models", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed[0]["lookahead_ms"] == 120 and listed[0]["active"]
    assert (
        cli.main(["models", "export", "m0001", "--format", "onnx", "-o", str(s.data_dir / "exp")])
        == 0
    )
    assert (s.data_dir / "exp" / "model.onnx").is_file()
    assert cli.main(["models", "promote", "m0042"]) == 1
    assert "m0042" in capsys.readouterr().err


@pytest.mark.slow
def test_api_trains_lists_and_downloads(labelled, client, worker):
    s, db = labelled
    r = client.post("/api/train", json={"preset": "nope"})
    assert r.status_code == 422
    assert client.get("/api/models/active").status_code == 404
    job = jobs.enqueue(db, train_params(preset="fast", grid=SMALL))
    assert _wait(db, job)["status"] == "done"
    models = client.get("/api/models").json()["models"]
    assert models[0]["version"] == "m0001" and "grouped" in models[0]["summary"]
    full = client.get("/api/models/m0001").json()
    assert "importance" in full["metrics"]
    d = client.get("/api/models/m0001/download/onnx")
    assert (
        d.status_code == 200 and d.headers["x-checksum-sha256"] == full["files"]["onnx"]["sha256"]
    )
    import hashlib

    assert hashlib.sha256(d.content).hexdigest() == full["files"]["onnx"]["sha256"]
    assert client.get("/api/models/m0001/download/pickle").status_code == 422
    assert client.post("/api/models/m0009/promote").json()["error"]["code"] == "not_found"
    r = client.post("/api/train", json={"preset": "fast", "lookahead_ms": 240})
    assert r.status_code == 202 and r.json()["job"]["kind"] == "train"


@pytest.mark.slow
def test_a_sweep_job_stores_points_and_a_plot(labelled, client, worker):
    s, db = labelled
    job = jobs.enqueue(
        db, jobs.SweepParams(kind="lookahead", preset="fast", values=[0, 240], grid=SMALL)
    )
    done = _wait(db, job, timeout=900)  # two trainings of two splits each
    assert done["status"] == "done", done
    pts = done["result"]["points"]
    assert [p["x_ms"] for p in pts] == [0, 240]
    # the fast preset (boosting) has no ablation step: no ablated points, no third line
    assert all(0 <= p["full"]["grouped"]["f"] <= 1 and p["ablated"] is None for p in pts)
    exp = client.get("/api/experiments").json()["experiments"][0]
    svg = client.get(f"/api/experiments/{exp['id']}/plot.svg")
    assert svg.headers["content-type"].startswith("image/svg+xml")
    assert svg.text.count("<polyline") == 2
    assert client.post("/api/experiments", json={"kind": "depth"}).status_code == 422
    assert (
        client.post("/api/experiments", json={"kind": "history", "values": [-1]}).status_code == 422
    )


PAPER_SMALL = {"forest__n_estimators": [20, 40], "forest__max_depth": [5]}


@pytest.mark.slow
def test_the_paper_grid_on_a_local_dask_cluster_gives_the_local_model(labelled):
    """The paper preset's grid, reduced (two forests, fewer rows, a small SVM for SVMSMOTE),
    once with local processes and once on a two-worker cluster: the same seeds give the
    same grid table, fold metrics, importance and model, and the fits ran on both workers."""
    distributed = pytest.importorskip("distributed")
    from prepare.train import train_model

    s, db = labelled
    kw = dict(
        preset="paper",
        grid=PAPER_SMALL,
        history_ms=1200,
        max_rows=1500,
        variant={"svm_rows": 500},
        seed=3,
    )
    local = train_model(db, s, **kw)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        dask = s.__class__(**{**s.__dict__, "dask_address": cluster.scheduler_address})
        with distributed.get_task_stream(client) as stream:
            remote = train_model(db, dask, **kw)
    assert local.metrics["backend"].startswith("local")
    assert remote.metrics["backend"] == f"dask: {cluster.scheduler_address}, 2 workers"
    fits = [t for t in stream.data if "_indexed" in str(t["key"])]
    assert len(fits) >= 3 and len({t["worker"] for t in fits}) == 2, len(fits)
    assert remote.params == local.params
    for key in ("grid", "stratified", "grouped", "ablation", "importance", "events"):
        assert remote.metrics[key] == local.metrics[key], key
    X = np.random.default_rng(0).normal(size=(50, len(local.spec.columns)))
    for r in (local, remote):  # the same summation order over the trees
        r.model.named_steps["forest"].n_jobs = 1
    np.testing.assert_array_equal(remote.model.predict_proba(X), local.model.predict_proba(X))


@pytest.mark.slow
def test_an_unreachable_scheduler_fails_the_training_or_falls_back_when_allowed(labelled):
    from prepare.errors import ConfigError
    from prepare.train import train_model

    s, db = labelled
    gone = s.__class__(**{**s.__dict__, "dask_address": "tcp://127.0.0.1:9"})
    with pytest.raises(ConfigError, match="PREPARE_DASK_ADDRESS='tcp://127.0.0.1:9'"):
        train_model(db, gone, preset="fast", grid=SMALL)
    r = train_model(
        db,
        gone.__class__(**{**gone.__dict__, "dask_fallback": True}),
        preset="fast",
        grid=SMALL,
        max_rows=1500,
    )
    assert r.metrics["backend"] == (
        "local: 2 processes (Dask scheduler tcp://127.0.0.1:9 unreachable)"
    )
