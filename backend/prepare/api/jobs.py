"""Routes for jobs: progress of long work, and cancelling it."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from prepare import jobs
from prepare.api.deps import DbDep

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


@router.get("", summary="Recent jobs, newest first")
def list_jobs(db: DbDep, limit: int = 50) -> dict[str, Any]:
    rows = db.query("SELECT * FROM jobs ORDER BY id DESC LIMIT ?", [max(1, min(limit, 500))])
    return {"jobs": [jobs.job_to_dict(r) for r in rows]}


@router.get("/{job_id}", summary="One job with its progress")
def get_job(job_id: int, db: DbDep) -> dict[str, Any]:
    return jobs.get_job(db, job_id)


@router.post("/{job_id}/cancel", summary="Cancel a queued or running job")
def cancel_job(job_id: int, db: DbDep) -> dict[str, Any]:
    return jobs.cancel(db, job_id)
