"""The model registry: versions with their record, the active one, files to download.

Each finished training job registers a version (``m0001`` ...) with its label snapshot,
runs, preset and parameters, metrics on both splits, feature spec, training time and code
version. A new version becomes active by itself only over no model or one that became
active by itself, only when its verdict is usable (:mod:`prepare.models._verdict`), with a
grouped out-of-fold event F of at least ``PREPARE_MIN_ACTIVE_F`` (a floor beside the
verdict), and no lower than the active one's on the same labels (:func:`candidate_why`);
otherwise it stays a candidate that a lead may promote, with a reason when it is not usable.
"""

from __future__ import annotations

import functools
import json
import shutil
import subprocess
from importlib.metadata import version
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import sqlite_utils

from prepare.calibration import PAPER_THRESHOLD, Calibration, from_card
from prepare.db import insert_row, json_default, transaction, utcnow
from prepare.errors import BadRequest, Conflict, NotFound
from prepare.features import FeatureSpec, embed, history_intact
from prepare.ingest import get_run, load_arrays
from prepare.models._experiments import get_experiment, list_experiments, store_experiment
from prepare.models._files import FILES, load_skops, sha256, write
from prepare.models._plot import deployment_svg, sweep_svg
from prepare.models._records import Experiment, ModelSummary, ModelVersion, PSlipTrace
from prepare.models._verdict import verdict
from prepare.settings import REPO_ROOT, Settings

if TYPE_CHECKING:
    from prepare.ingest import Run

__all__ = [
    "FILES",
    "Experiment",
    "ModelSummary",
    "ModelVersion",
    "PSlipTrace",
    "active_model",
    "candidate_why",
    "code_version",
    "deployment_svg",
    "export",
    "get_experiment",
    "get_model",
    "list_experiments",
    "list_models",
    "load_model",
    "model_dir",
    "p_slip_trace",
    "promote",
    "rank_items",
    "register",
    "rollback",
    "sha256",
    "store_experiment",
    "sweep_svg",
]

_JSON = ("params", "metrics", "spec", "runs", "files")


def model_dir(settings: Settings, version: str) -> Path:
    """The folder of a model version's files."""
    return settings.data_dir / "models" / version


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    try:
        rev = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{version('prepare-annotator')}+{rev or 'unknown'}"


def _row(r: dict[str, Any], *, full: bool = True) -> dict[str, Any]:
    out = {k: (json.loads(v) if k in _JSON else v) for k, v in r.items()}
    out["active"] = bool(out["active"])
    out["verdict"] = verdict(out["metrics"])
    if not full:
        m = out.pop("metrics")
        out["summary"] = {
            s: {k: m[s][k]["mean"] for k in ("precision", "recall", "f", "pr_auc")}
            for s in ("stratified", "grouped")
        }
        out["ablated"] = m.get("ablation", {}).get("used", False)
        ev = m.get("events")  # models trained before event metrics have none
        out["summary"]["events"] = (
            None
            if ev is None
            else {
                k: ev[k]
                for k in (
                    "threshold",
                    "precision",
                    "recall",
                    "f",
                    "false_alarms_per_min",
                    "median_lead_ms",
                    "events",
                    "alarms",
                )
            }
            # events of 100 ms or more alone (None: trained before they were scored apart)
            | {"long": {k: ev["long"][k] for k in _LONG} if "long" in ev else None}
        )
    return out


_LONG = ("precision", "recall", "f", "events", "caught", "short_events_left_out")


def register(
    db: sqlite_utils.Database,
    settings: Settings,
    result,
    *,
    job_id: int | None = None,
    history_ms: int,
    lookahead_ms: int,
) -> ModelVersion:
    """Write a trained model's files and record it as a new version."""
    with transaction(db):
        n = db.execute("SELECT COALESCE(MAX(id), 0) + 1 FROM models").fetchone()[0]
        version = f"m{n:04d}"
        card = _card(result, version, history_ms, lookahead_ms)
        files = write(model_dir(settings, version), result.model, card)
        why = candidate_why(active_model(db), result, settings.min_active_f)
        if why is None:
            db.execute("UPDATE models SET active = 0 WHERE active = 1")
        row = {
            "id": n,
            "version": version,
            "job_id": job_id,
            "preset": result.preset,
            "history_ms": history_ms,
            "lookahead_ms": lookahead_ms,
            "params": json.dumps(result.params),
            "metrics": json.dumps(result.metrics, default=json_default),
            "spec": json.dumps(result.spec.to_dict()),
            "label_snapshot": result.data["label_snapshot"],
            "runs": json.dumps(result.data["runs"]),
            "rows": result.data["rows"],
            "train_seconds": round(result.seconds, 2),
            "code_version": card["code_version"],
            "files": json.dumps(files),
            "active": int(why is None),
            "activated_at": utcnow() if why is None else None,
            "created_at": card["created_at"],
            "activated_by": "auto" if why is None else None,
            "candidate_why": why,
        }
        insert_row(db, "models", row)
    return get_model(db, version)


def _card(result, version: str, history_ms: int, lookahead_ms: int) -> dict[str, Any]:
    """The model card that travels with the files: what it is, how it was judged, from what."""
    mets = result.metrics
    return {
        "version": version,
        "preset": result.preset,
        "params": result.params,
        "spec": result.spec.to_dict(),
        "history_ms": history_ms,
        "lookahead_ms": lookahead_ms,
        # p_slip is the calibrated vote share; the threshold a recommendation beside 0.5
        "calibration": mets.get("calibration"),
        "threshold": mets["threshold"],
        "thresholds": {
            "recommended": mets["threshold"],
            "recommended_by": mets["events"].get("chosen_by"),
            "paper": PAPER_THRESHOLD,
        },
        "metrics": {s: mets[s] for s in ("stratified", "grouped")}
        | {"events": {k: v for k, v in mets["events"].items() if k != "curve"}},
        # fewer folds or shorter blocks when the labels were few, and why
        "validation": mets.get("validation"),
        "labels": mets.get("labels"),
        "label_snapshot": result.data["label_snapshot"],
        "runs": result.data["runs"],
        "robot": result.spec.robot,  # a model is for one robot, its geometry in the spec
        "code_version": code_version(),
        "created_at": utcnow(),
    }


def candidate_why(active: ModelVersion | None, result, min_f: float) -> str | None:
    """Why a new model does not become active by itself, or None when it does: only over
    no model or one that became active by itself, with grouped out-of-fold event F at
    least ``min_f`` and no lower than the active model's on the same labels."""
    f = result.metrics["events"]["f"]
    if active is not None and active.get("activated_by") != "auto":
        return (
            f"{active['version']} was made active by a lead: a lead promotes the next one "
            "(a model never replaces a lead's choice by itself)"
        )
    judged = verdict(result.metrics)
    if not judged["usable"]:
        return f"it is not usable, so it does not drive a robot by itself. {judged['text']}"
    if f < min_f:
        return (
            f"it catches too few slips, or raises too many false alarms, to become active by "
            f"itself: its event F in validation is {f:.2f}, below the {min_f:.2f} a model needs"
        )
    old = None if active is None else active["metrics"].get("events", {}).get("f")
    if (
        active is not None
        and old is not None
        and active["label_snapshot"] == result.data["label_snapshot"]
        and f < old
    ):
        return (
            f"on the same labels it does worse than {active['version']}: event F {f:.2f} in "
            f"validation against {old:.2f}"
        )
    return None


def list_models(db: sqlite_utils.Database) -> list[ModelSummary]:
    """Every model version, newest first, without the bulky metrics."""
    rows = db.query("SELECT * FROM models ORDER BY id DESC")
    return [cast(ModelSummary, _row(r, full=False)) for r in rows]


def get_model(db: sqlite_utils.Database, ref: str | int) -> ModelVersion:
    """A version by name (``m0003``), id, or ``active``."""
    if ref == "active":
        rows = list(db.query("SELECT * FROM models WHERE active = 1"))
        if not rows:
            raise NotFound("no model is active yet: train one first")
    else:
        rows = list(
            db.query("SELECT * FROM models WHERE version = ? OR id = ?", [str(ref), _int(ref)])
        )
        if not rows:
            raise NotFound(f"model {ref!r} does not exist", model=str(ref))
    return cast(ModelVersion, _row(rows[0]))


def _int(ref) -> int:
    try:
        return int(ref)
    except (TypeError, ValueError):
        return -1


def active_model(db: sqlite_utils.Database) -> ModelVersion | None:
    """The active model version, or None before any."""
    rows = list(db.query("SELECT * FROM models WHERE active = 1"))
    return cast(ModelVersion, _row(rows[0])) if rows else None


def promote(db: sqlite_utils.Database, ref: str | int, *, reason: str = "") -> ModelVersion:
    """Make a version the active one. One whose verdict is not usable needs ``reason`` (a
    lead's words, kept with the version): it will drive a robot's safe mode."""
    model = get_model(db, ref)
    reason = reason.strip()[:500]
    if not model["verdict"]["usable"] and not reason:
        raise Conflict(
            f"{model['version']} is not usable ({model['verdict']['text']}) To make it "
            "active anyway, say why: --reason in the CLI, the reason field in the API",
            model=model["version"],
        )
    with transaction(db):
        db.execute("UPDATE models SET active = 0 WHERE active = 1")
        db.execute(
            "UPDATE models SET active = 1, activated_at = ?, activated_by = 'lead', "
            "activation_reason = ? WHERE id = ?",
            [utcnow(), reason or None, model["id"]],
        )
    return get_model(db, model["id"])


def rollback(db: sqlite_utils.Database, *, reason: str = "") -> ModelVersion:
    """Re-activate the version that was active before the current one (``reason``: as
    :func:`promote` needs for one that is not usable)."""
    rows = list(
        db.query(
            "SELECT id FROM models WHERE active = 0 AND activated_at IS NOT NULL "
            "ORDER BY activated_at DESC, id DESC LIMIT 1"
        )
    )
    if not rows:
        raise Conflict("no earlier active version to roll back to")
    return promote(db, rows[0]["id"], reason=reason)


def export(
    db: sqlite_utils.Database, settings: Settings, ref: str | int, fmt: str, out_dir: Path
) -> list[Path]:
    """Copy a version's ``fmt`` file and its card into ``out_dir`` (the predictor's input)."""
    if fmt not in ("onnx", "skops"):
        raise BadRequest(f"format {fmt!r}; expected onnx or skops", format=fmt)
    model = get_model(db, ref)
    src = model_dir(settings, model["version"])
    out_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for key in (fmt, "card"):
        path = src / FILES[key]
        if sha256(path) != model["files"][key]["sha256"]:
            raise Conflict(f"{path} does not match its recorded sha256: the file was changed")
        out.append(Path(shutil.copy2(path, out_dir / FILES[key])))
    return out


def load_model(settings: Settings, model: ModelVersion):
    """(scikit-learn model, FeatureSpec) of a registered version. Kept for the next call
    (a version's files never change; the review page asks for p_slip on every item)."""
    path = model_dir(settings, model["version"]) / FILES["skops"]
    return _load(str(path), path.stat().st_mtime_ns, json.dumps(model["spec"]))


@functools.lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int, spec_json: str):
    return load_skops(Path(path)), FeatureSpec.from_dict(json.loads(spec_json))


def _p_slip(cal: Calibration | None, est, rows: np.ndarray) -> np.ndarray:
    """p_slip as the deployed predictor computes it: the vote share, then the calibration
    the model was trained with (``from_card``; None for models trained before it)."""
    p = est.predict_proba(rows)[:, 1]
    return p if cal is None else cal(p)


def p_slip_trace(
    db: sqlite_utils.Database, settings: Settings, run: Run, start_ns: int, end_ns: int
) -> PSlipTrace | None:
    """The active model's p_slip on the tick clock in [start_ns, end_ns) of ``run``, for the
    review page: {version, threshold, t_ns, p_slip (None where the history is incomplete)}.
    None when no model is active."""
    # here, not at the top: keeps scikit-learn out of start-up
    from prepare.train import run_channels

    model = active_model(db)
    if model is None:
        return None
    est, spec = load_model(settings, model)
    if spec.robot != run.robot:
        return None  # another robot's model says nothing of this run
    arrays = load_arrays(settings.data_dir, run)
    lo, hi = (int(v) for v in np.searchsorted(arrays.tick_t_ns, [start_ns, end_ns]))
    first = max(0, lo - spec.history - 1)  # the history the first row needs
    t, valid, chans = run_channels(spec, arrays, slice(first, hi))
    ends = np.arange(lo - first, hi - first)
    ok = history_intact(valid, spec.history)[ends]
    p = np.full(len(ends), np.nan)
    if ok.any():
        rows_ = embed(spec, chans, ends[ok]).astype(np.float64)
        good = ~np.isnan(rows_).any(axis=1)
        cal = from_card(model["metrics"])
        p[np.flatnonzero(ok)[good]] = _p_slip(cal, est, rows_[good])
    return {
        "version": model["version"],
        "threshold": model["metrics"].get("threshold", 0.5),
        "lookahead_ms": model["lookahead_ms"],
        "t_ns": t[lo - first :].tolist(),
        "p_slip": [None if np.isnan(v) else round(float(v), 4) for v in p],
    }


def rank_items(db: sqlite_utils.Database, settings: Settings, model: ModelVersion) -> int:
    """Set ``items.p_slip`` (the highest p_slip inside each unreviewed item) for the
    queue's uncertainty order. Returns the number of items scored."""
    # here, not at the top: keeps scikit-learn out of start-up
    from prepare.train import run_channels

    est, spec = load_model(settings, model)
    cal = from_card(model["metrics"])  # read once, not per item
    items = list(
        db.query(
            "SELECT i.id, i.run_id, i.start_ns, i.end_ns FROM items i WHERE "
            "i.active = 1 AND NOT EXISTS (SELECT 1 FROM current_labels c WHERE "
            "c.item_id = i.id)"
        )
    )
    scores = []
    for run_id in sorted({i["run_id"] for i in items}):
        run = get_run(db, run_id)
        if run.robot != spec.robot:
            continue  # another robot's items keep no p_slip from this model
        t, valid, chans = run_channels(spec, load_arrays(settings.data_dir, run))
        ok = history_intact(valid, spec.history)
        for it in (i for i in items if i["run_id"] == run_id):
            lo, hi = np.searchsorted(t, [it["start_ns"], it["end_ns"]])
            ends = np.arange(lo, hi)[ok[lo:hi]]
            if len(ends):
                p = _p_slip(cal, est, embed(spec, chans, ends).astype(np.float64))
                scores.append((float(p.max()), it["id"]))
    with transaction(db):
        db.conn.executemany("UPDATE items SET p_slip = ? WHERE id = ?", scores)
    return len(scores)
