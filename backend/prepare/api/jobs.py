"""Routes for jobs: progress of long work, and cancelling it."""

from __future__ import annotations

import asyncio
import time
from typing import Annotated, Any, cast

from fastapi import APIRouter, Query, Request

from prepare import jobs
from prepare.api.deps import DbDep
from prepare.api.schemas import Jobs
from prepare.db import connect
from prepare.errors import NotFound
from prepare.jobs import Job

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


async def wait_for(settings, job_id: int, timeout: float) -> Job:
    """The job once it has ended, or as it stands after ``timeout`` seconds (a route's
    ``wait``): polled on the route's own connection, the event loop free meanwhile."""
    deadline = time.monotonic() + timeout
    db = connect(settings)
    try:
        while True:
            job = jobs.get_job(db, job_id)
            if job["status"] in jobs.TERMINAL or time.monotonic() > deadline:
                return job
            await asyncio.sleep(0.05)
    finally:
        db.close()


PUBLIC = (
    "id",
    "kind",
    "status",
    "progress",
    "stage",
    "created_at",
    "started_at",
    "finished_at",
    "created_by",
)


def _seen_by(user: dict[str, Any], job: Job) -> Job | None:
    """A lead sees every job. An annotator sees their own, and the system's (the demo, an
    automatic retraining) as progress only: no parameters, results or errors; no other
    user's at all."""
    if user["role"] != "annotator" or job["created_by"] == user["username"]:
        return job
    if job["created_by"] is None:
        return cast(Job, {k: v for k, v in job.items() if k in PUBLIC})
    return None


@router.get("", summary="Recent jobs, newest first (an annotator: their own and the system's)")
def list_jobs(
    request: Request,
    db: DbDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    before: Annotated[int | None, Query(description="a page's next: older jobs")] = None,
) -> Jobs:
    user = request.state.user
    mine = user["username"] if user["role"] == "annotator" else None
    found = jobs.list_jobs(db, limit=limit, own_or_system=mine, before=before)
    seen = [s for job in found if (s := _seen_by(user, job)) is not None]
    return Jobs(jobs=seen, next=found[-1]["id"] if len(found) == limit else None)


@router.get("/{job_id}", summary="One job with its progress")
def get_job(job_id: int, request: Request, db: DbDep) -> Job:
    seen = _seen_by(request.state.user, jobs.get_job(db, job_id))
    if seen is None:
        raise NotFound(f"job {job_id} does not exist", job_id=job_id)
    return seen


@router.post("/{job_id}/cancel", summary="Cancel a queued or running job")
def cancel_job(job_id: int, db: DbDep) -> Job:
    return jobs.cancel(db, job_id)
