"""The API's response bodies: the stages' records (``prepare.jobs.Job``,
``prepare.review.LabelEvent`` ...) and the envelopes the routes put them in.

Every body is strict (:func:`prepare.records.record`): a route that answers with a key its
model does not declare fails with a 500 in the tests, so the OpenAPI cannot fall behind.
"""

from __future__ import annotations

from typing import Any, Literal, NotRequired

from typing_extensions import TypedDict

from prepare.auth import AuditEntry, TokenInfo, TokenMade, User
from prepare.detect import ScoreTrace
from prepare.ingest import Run
from prepare.jobs import Job
from prepare.models import Experiment, ModelSummary, PSlipTrace
from prepare.predict import DeploymentRef
from prepare.records import Ns, record
from prepare.review import ClaimedItem, ItemState, LabelEvent
from prepare.stats import RunWork


@record()
class ErrorDetail(TypedDict):
    code: str
    message: str
    detail: dict[str, Any]


@record(
    {
        "error": {
            "code": "not_found",
            "message": "run 9 does not exist",
            "detail": {"run_id": 9},
        }
    }
)
class ErrorBody(TypedDict):
    """The one error shape: a code to branch on, a message naming the bad value and what was
    expected, and the values as detail."""

    error: ErrorDetail


_WHEN = {
    400: "A bad value: the message names it and what was expected",
    401: "Not logged in, or a bad or expired token",
    403: "Logged in, but the role or the token's scope does not allow it",
    404: "No such run, item, job, model ...",
    409: "A conflict with the current state (a lease, an undo of an undo ...)",
    413: "The body is over its cap",
    415: "The uploaded file is not a log this tool reads (MCAP, ROS 1 bag, ROS 2 .db3, CSV)",
    422: "The request does not match its schema",
    429: "Too many failed log-ins; the Retry-After header says when to try again",
}
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorBody, "description": why} for code, why in _WHEN.items()
}
"""The error responses every route declares (included by the app factory)."""


@record({"status": "ok", "version": "0.1.0+8f2f200"})
class Health(TypedDict):
    """Liveness, the version, and the supervised worker's state when ``prepare serve`` runs
    one (``running``, ``restarting`` with the last exit, ``stopped`` or ``dead``); status
    ``damaged`` when the database failed its check (``damage`` says how, and what to do)."""

    status: Literal["ok", "damaged"]
    version: str
    worker: NotRequired[dict[str, Any]]
    damage: NotRequired[dict[str, Any]]  # when annotations.db failed its check: what to do


@record()
class LoggedIn(TypedDict):
    """The user, and the CSRF token to echo in ``X-CSRF-Token`` (it is in a cookie too)."""

    user: User
    csrf: str
    demo: NotRequired[bool]


@record()
class Me(TypedDict):
    user: User | None


@record()
class LoggedOut(TypedDict):
    logged_out: bool


@record()
class Tokens(TypedDict):
    tokens: list[TokenInfo]


@record()
class PasswordChanged(TypedDict):
    """The other sessions have ended; the tokens are listed for the user to revoke."""

    user: User
    tokens: list[TokenInfo]


@record()
class NewToken(TokenMade):
    """The token itself is shown once, here."""

    token: str


@record()
class Revoked(TypedDict):
    revoked: int


@record()
class Users(TypedDict):
    users: list[User]


@record()
class OneUser(TypedDict):
    user: User


@record()
class NewUser(TypedDict):
    """The new user and their one-time password, shown once (they must change it)."""

    user: User
    one_time_password: str | None


@record()
class AuditLog(TypedDict):
    """Newest first; ``next``: the ``before`` of the next page (None: no more)."""

    entries: list[AuditEntry]
    next: int | None


@record()
class Runs(TypedDict):
    """Oldest first; ``next``: the ``after`` of the next page (None: no more)."""

    runs: list[Run]
    next: int | None


@record()
class Uploaded(TypedDict):
    """201 a new run, 200 a log stored before (``existing``), 202 the ingest job still
    running (then no ``run``)."""

    job: Job
    run: NotRequired[Run]
    existing: NotRequired[bool]


@record()
class Signals(TypedDict):
    """Signals on the tick clock; null where a sample is missing."""

    run_id: int
    t_ns: list[Ns]
    valid: list[bool]
    signals: dict[str, list[float | None]]


@record()
class Jobs(TypedDict):
    """Newest first; ``next``: the ``before`` of the next page (None: no more)."""

    jobs: list[Job]
    next: int | None


@record()
class Queued(TypedDict):
    """The job that will do the work: poll ``GET /api/jobs/{id}``; ``note`` says when the ask
    joined a job already queued or running, or queued behind one."""

    job: Job
    note: NotRequired[str]


@record({"detectors": ["combined", "kinematic", "paper", "stance"], "default": "stance"})
class Detectors(TypedDict):
    detectors: list[str]
    default: str


@record()
class Traces(TypedDict):
    """The anomaly score and the active model's p_slip (null: none yet)."""

    run_id: int
    anomaly: ScoreTrace | None
    p_slip: PSlipTrace | None


@record()
class Next(TypedDict):
    """The claimed item, or null when none is left."""

    item: ClaimedItem | None


@record()
class Released(TypedDict):
    released: bool


@record()
class Submitted(LabelEvent):
    """The stored event, and the jobs it queued by itself, if any."""

    retrain_job: NotRequired[int]
    operating_point_job: NotRequired[int]


@record()
class Labels(TypedDict):
    """In id order; ``next``: the ``after`` of the next page (None: no more)."""

    labels: list[LabelEvent]
    next: int | None


@record()
class Disputed(TypedDict):
    items: list[ItemState]


@record()
class Imported(TypedDict):
    """200: the import job ended, with its counts; 202: it still runs (then only ``job``)."""

    job: Job
    rows: NotRequired[int]
    imported: NotRequired[int]
    retrain_job: NotRequired[int]
    operating_point_jobs: NotRequired[list[int]]


@record()
class Worklist(TypedDict):
    """Per run, newest first: items, reviewed, left, confirmed slips (spans), effort
    reduction, and where detection and training stand."""

    runs: list[RunWork]


@record()
class Experiments(TypedDict):
    experiments: list[Experiment]


@record()
class Models(TypedDict):
    models: list[ModelSummary]


@record()
class Deployments(TypedDict):
    deployments: list[DeploymentRef]


@record()
class Cursor(TypedDict):
    cursor_ns: Ns


@record()
class Closed(TypedDict):
    closed: str


def media(*types: str, model: type | None = None) -> dict[int | str, dict[str, Any]]:
    """The 200 response of a route that answers with a file or a picture, in ``types``
    (and as JSON in ``model``'s shape, when given)."""
    ok: dict[str, Any] = {"content": {t: {} for t in types}, "description": "The file"}
    if model is not None:
        ok["model"] = model
    return {200: ok}
