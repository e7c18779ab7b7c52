"""Routes for jobs: progress of long work, and cancelling it."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse
from pydantic import TypeAdapter

from prepare import jobs
from prepare.api.deps import LEAD, Annotator, DbDep
from prepare.api.schemas import Jobs
from prepare.auth import User
from prepare.db import connect
from prepare.errors import NotFound, error_from_dict
from prepare.jobs import Job

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


async def settle(settings, db, job_id: int, wait: float) -> Job:
    """For a route that queues work and may wait for it (an upload, a label import): the job
    once it has ended or after ``wait`` seconds (0: as it stands), and a failed job's stored
    error raised as the error it was."""
    job = await _wait_for(settings, job_id, wait) if wait else jobs.get_job(db, job_id)
    error = job.get("error")
    if job["status"] == "failed" and error:
        raise error_from_dict(error)
    return job


def answer(model: Any, body: Any, status: int) -> JSONResponse:
    """``body`` as ``model`` with a status that depends on the outcome (200/201/202): the
    route's response model is bypassed by a JSONResponse, so the body is validated here."""
    return JSONResponse(TypeAdapter(model).dump_python(body, mode="json"), status_code=status)


async def _wait_for(settings, job_id: int, timeout: float) -> Job:
    """Polled on a connection of its own, the event loop free meanwhile."""
    db = connect(settings)
    try:
        for job in jobs.watch(db, job_id, timeout_s=timeout):
            if job["status"] not in jobs.TERMINAL:
                await asyncio.sleep(0.05)
        return job
    finally:
        db.close()


def _seen_by(user: User, job: Job) -> Job | None:
    """A lead sees every job. An annotator sees their own, and the system's (the demo, an
    automatic retraining) as progress only: no parameters, results or errors; no other
    user's at all."""
    if user["role"] != "annotator" or job["created_by"] == user["username"]:
        return job
    if job["created_by"] is None:
        public = job.copy()
        public.pop("attempts", None)
        public.pop("params", None)
        public.pop("result", None)
        public.pop("error", None)
        return public
    return None


@router.get("", summary="Recent jobs, newest first (an annotator: their own and the system's)")
def list_jobs(
    user: Annotator,
    db: DbDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    before: Annotated[int | None, Query(description="a page's next: older jobs")] = None,
) -> Jobs:
    mine = user["username"] if user["role"] == "annotator" else None
    found = jobs.list_jobs(db, limit=limit, own_or_system=mine, before=before)
    seen = [s for job in found if (s := _seen_by(user, job)) is not None]
    return Jobs(jobs=seen, next=found[-1]["id"] if len(found) == limit else None)


@router.get("/{job_id}", summary="One job with its progress")
def get_job(job_id: int, user: Annotator, db: DbDep) -> Job:
    seen = _seen_by(user, jobs.get_job(db, job_id))
    if seen is None:
        raise NotFound(f"job {job_id} does not exist", job_id=job_id)
    return seen


@router.post("/{job_id}/cancel", dependencies=[LEAD], summary="Cancel a queued or running job")
def cancel_job(job_id: int, db: DbDep) -> Job:
    return jobs.cancel(db, job_id)
