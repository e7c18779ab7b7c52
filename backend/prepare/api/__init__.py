"""The HTTP API: ``create_app(settings)`` builds the FastAPI app; no module globals."""

from __future__ import annotations

import contextlib
import sqlite3

from fastapi import Depends, FastAPI
from fastapi.responses import FileResponse, HTMLResponse

import prepare
from prepare._damage import WHAT_TO_DO, check_database, damage, report_damage
from prepare.api import access, auth, errors, jobs, models, predict, replay, review, runs
from prepare.api._bodies import BodyLimit
from prepare.api._hosts import HostGuard, allowed_hosts
from prepare.api._pages import Pages, page
from prepare.api._throttle import LoginThrottle
from prepare.api.deps import PUBLIC, bounded_ints, int64_schema
from prepare.api.schemas import ERRORS, Health
from prepare.auth import end_demo_sessions
from prepare.db import connect
from prepare.errors import DatabaseDamaged
from prepare.jobs import worker_state
from prepare.replay import ReplayManager
from prepare.settings import REPO_ROOT, Settings

__all__ = ["create_app"]

FRONTEND_DIR = REPO_ROOT / "frontend"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from the environment); migrates the database."""
    settings = settings or Settings.from_env()
    hosts = allowed_hosts(settings)  # refuses a non-loopback bind without the list
    _open_and_check(settings)
    _sweep_partial_uploads(settings)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        app.state.replay.start_reaper()
        yield
        app.state.replay.close_all()

    app = FastAPI(
        title="PrePARE Annotator",
        version=prepare.__version__,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,  # /docs below: no CDN under the CSP
        description="Slip labels and slip predictors from legged-robot logs.",
        dependencies=[Depends(access.authorize), Depends(bounded_ints)],
    )
    app.state.settings = settings
    plain_openapi = app.openapi
    app.openapi = lambda: access.with_roles(  # type: ignore[method-assign]
        int64_schema(plain_openapi()), access.rules(app)
    )
    app.state.replay = ReplayManager(settings)
    app.state.login_throttle = LoginThrottle(key_file=settings.data_dir / "device.key")
    errors.install(app)
    for module in (auth, runs, jobs, review, replay, models, predict):
        app.include_router(module.router, responses=ERRORS)  # the one error shape

    _meta_routes(app, settings)
    app.add_middleware(BodyLimit, limit=settings.max_json_bytes)
    app.add_middleware(SecurityHeaders)
    app.add_middleware(HostGuard, allowed=hosts)  # outermost: before any route or header
    app.mount("/", Pages(directory=FRONTEND_DIR, html=True), name="frontend")
    return app


def _open_and_check(settings: Settings) -> None:
    """Migrate, check the database (``PRAGMA quick_check``) and end the demo sessions of an
    earlier process. A damaged page is said (health, the pages' banner) and the app starts,
    so that a lead can read what to do; a database that cannot even be opened stops it."""
    try:
        db = connect(settings, migrate=True)
    except sqlite3.DatabaseError as exc:
        report_damage(None, settings, str(exc), by="start-up")
        raise DatabaseDamaged(
            f"{settings.db_path} cannot be opened ({exc}): {WHAT_TO_DO}"
        ) from None
    try:
        if check_database(db, settings, by="start-up") == "ok":
            end_demo_sessions(db)  # those of an earlier process
    finally:
        db.close()


def _meta_routes(app: FastAPI, settings: Settings) -> None:
    """Health (with the worker's state), the API docs page and the run deep link."""

    @app.get(
        "/api/health",
        dependencies=[PUBLIC],
        tags=["meta"],
        summary="Liveness and version",
        responses=ERRORS,
    )
    def health() -> Health:
        out = Health(status="ok", version=prepare.__version__)
        found = damage(settings)
        if found is not None:
            out["status"] = "damaged"
            out["damage"] = found
        state = worker_state(settings)
        if state is not None:
            keep = ("state", "restarts", "since", "last_exit", "retry_in_s")
            out["worker"] = {k: state[k] for k in keep if k in state}
        return out

    @app.get("/docs", dependencies=[PUBLIC], include_in_schema=False)
    def docs_page() -> FileResponse:
        return FileResponse(FRONTEND_DIR / "docs.html")

    @app.get("/runs/{run_id}", dependencies=[PUBLIC], include_in_schema=False)
    def run_page(run_id: int) -> HTMLResponse:
        # a shareable deep link, /runs/ID?t=NS: the review page opens the run at t
        return page(FRONTEND_DIR / "review.html")


def _sweep_partial_uploads(settings: Settings) -> None:
    """Remove the ``.part`` files of uploads cut off by a crash (a finished upload is renamed
    to ``.upload`` for its ingest job before the request answers, so none is lost)."""
    for part in (settings.data_dir / "uploads").glob("*.part"):
        part.unlink(missing_ok=True)


class SecurityHeaders:
    """Adds the Content-Security-Policy and friends to every HTTP response. A plain ASGI
    middleware: Starlette's ``BaseHTTPMiddleware`` streams each response through an extra
    task, about a millisecond a request on this kind of machine."""

    HEADERS = [
        # the replay iframe is viser relayed under /api/replay; nothing loads from outside
        (
            b"content-security-policy",
            b"default-src 'self'; img-src 'self' data: blob:; "
            b"style-src 'self' 'unsafe-inline'; frame-src 'self'; "
            b"connect-src 'self'; object-src 'none'; base-uri 'none'; "
            b"frame-ancestors 'self'",
        ),
        (b"x-content-type-options", b"nosniff"),
        (b"referrer-policy", b"same-origin"),
    ]

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message) -> None:
            if message["type"] == "http.response.start":
                have = {k.lower() for k, _ in message.get("headers", [])}
                extra = [(k, v) for k, v in self.HEADERS if k not in have]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)
