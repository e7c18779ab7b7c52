"""The handlers of the log jobs: ingest, demo, detection and the deployment replay. Each
registers itself for its job kind (the operating point's is in :mod:`._operating`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from prepare.ingest import ingest_file
from prepare.jobs._operating import after_import, detect_and_queue
from prepare.jobs._params import (
    DemoParams,
    DeployParams,
    DetectParams,
    ImportLabelsParams,
    IngestParams,
)
from prepare.jobs._queue import JobContext, enqueue, handler
from prepare.jobs._triggers import demo_part
from prepare.models import get_model
from prepare.predict import deployment, store_deployment
from prepare.review import SpanLimits, import_csv
from prepare.simulate import simulate


def ingest_then_detect(
    db,
    settings,
    path: Path,
    *,
    detect: Literal["now", "queue", "no"] = "now",
    file_name: str | None = None,
    site: str | None = None,
    joint_map: dict[str, str] | None = None,
    robot: str | None = None,
    progress: Callable[[float, str], None] | None = None,
    detect_progress: Callable[[float, str], None] | None = None,
):
    """The one ingest-then-detect path (an upload's job, the demo, ``prepare ingest``): the
    log ingested, then, unless it was ingested before, detected ``now`` here, or ``queue``d
    as a detect job of its own (an upload: its progress and retries apart), or ``no``t.
    (IngestResult, {"run_id", "existing", "detection"? | "detect_job"?})."""
    result = ingest_file(
        db,
        settings,
        path,
        file_name=file_name,
        site=site,
        joint_map=joint_map,
        robot=robot,
        progress=progress,
    )
    out: dict[str, Any] = {"run_id": result.run.id, "existing": result.existing}
    if result.existing or detect == "no":
        return result, out
    if detect == "queue":
        out["detect_job"] = enqueue(db, DetectParams(run_id=result.run.id))
    else:
        out["detection"] = detect_and_queue(db, settings, result.run.id, progress=detect_progress)
    return result, out


@handler(IngestParams)
def _ingest(ctx: JobContext[IngestParams]) -> dict[str, Any]:
    p = ctx.params
    upload = Path(p.path)
    try:
        _, out = ingest_then_detect(
            ctx.db,
            ctx.settings,
            upload,
            detect="queue",
            file_name=p.file_name,
            site=p.site,
            joint_map=p.joint_map,
            robot=p.robot,
            progress=ctx.progress,
        )
    finally:
        if p.delete_after:
            upload.unlink(missing_ok=True)
    return out


@handler(DetectParams)
def _detect(ctx: JobContext[DetectParams]) -> dict[str, Any]:
    p = ctx.params
    return detect_and_queue(
        ctx.db,
        ctx.settings,
        p.run_id,
        detector=p.detector,
        contamination=p.contamination,
        threshold=p.threshold,
        progress=ctx.progress,
    )


@handler(DemoParams)
def _demo(ctx: JobContext[DemoParams]) -> dict[str, Any]:
    """Simulate one part of the built-in demo (once; reused when already there), ingest and
    detect it, and queue the next part."""
    folder = ctx.settings.data_dir / "demo"
    p = ctx.params
    stem = f"demo_seed{p.seed}_{p.minutes:g}min_imu"  # made again since logs carry an IMU
    path = folder / f"{stem}.mcap"
    if not path.exists():
        simulate(
            minutes=p.minutes,
            seed=p.seed,
            out_dir=folder,
            stem=stem,
            progress=lambda f, s: ctx.progress(0.8 * f, f"demo: {s}"),
        )
    out: dict[str, Any] = {"log": str(path)}
    if p.part + 1 < p.parts:  # queued first: another worker may simulate it meanwhile
        out["next_part_job"] = enqueue(ctx.db, demo_part(p.part + 1))
    _, done = ingest_then_detect(
        ctx.db,
        ctx.settings,
        path,
        site="demo (simulated)",
        progress=lambda f, s: ctx.progress(0.8 + 0.15 * f, f"demo: {s}"),
        detect_progress=lambda f, s: ctx.progress(0.95 + 0.05 * f, f"demo: {s}"),
    )
    return done | out


@handler(ImportLabelsParams)
def _import_labels(ctx: JobContext[ImportLabelsParams]) -> dict[str, Any]:
    """A label CSV the API received (``POST /api/labels/import``), written in batches with
    progress, then the retraining and recalibration its labels call for. The file goes when
    the job ends; a worker killed mid-way leaves it for the retry, which adds only the rest."""
    path = Path(ctx.params.path)
    try:
        text = path.read_text(encoding="utf-8")
        out: dict[str, Any] = dict(
            import_csv(
                ctx.db,
                text,
                progress=lambda f, s: ctx.progress(0.05 + 0.9 * f, s),
                limits=SpanLimits.of(ctx.settings),
            )
        )
    finally:
        path.unlink(missing_ok=True)
    return out | after_import(ctx.db, ctx.settings)


@handler(DeployParams)
def _deploy(ctx: JobContext[DeployParams]) -> dict[str, Any]:
    """Deployment replay of a run through the predictor with a registered model."""
    p = ctx.params
    model = get_model(ctx.db, p.model)
    ctx.progress(0.05, f"replaying run {p.run_id} through {model['version']}")
    record = deployment(ctx.db, ctx.settings, p.run_id, model, progress=ctx.progress)
    store_deployment(ctx.db, record, job_id=ctx.job["id"])
    return record
