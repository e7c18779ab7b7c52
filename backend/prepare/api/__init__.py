"""The HTTP API: ``create_app(settings)`` builds the FastAPI app; no module globals."""

from __future__ import annotations

import contextlib
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

import prepare
from prepare.api import access, auth, errors, jobs, models, predict, replay, review, runs
from prepare.db import connect
from prepare.settings import REPO_ROOT, Settings

__all__ = ["create_app"]

FRONTEND_DIR = REPO_ROOT / "frontend"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from the environment); migrates the database."""
    settings = settings or Settings.from_env()
    connect(settings, migrate=True).close()
    from prepare.replay import ReplayManager

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        app.state.replay.close_all()

    app = FastAPI(title="PrePARE Annotator", version=prepare.__version__, lifespan=lifespan,
                  description="Slip labels and slip predictors from legged-robot logs.",
                  dependencies=[Depends(access.authorize)])
    app.state.settings = settings
    app.state.replay = ReplayManager(settings)
    errors.install(app)
    app.include_router(auth.router)
    app.include_router(runs.router)
    app.include_router(jobs.router)
    app.include_router(review.router)
    app.include_router(replay.router)
    app.include_router(models.router)
    app.include_router(predict.router)

    @app.get("/api/health", tags=["meta"], summary="Liveness and version")
    def health() -> dict[str, Any]:
        return {"status": "ok", "version": prepare.__version__}

    @app.get("/runs/{run_id}", include_in_schema=False)
    def run_page(run_id: int) -> FileResponse:
        # a shareable deep link, /runs/ID?t=NS: the review page opens the run at t
        return FileResponse(FRONTEND_DIR / "review.html")

    app.add_middleware(SecurityHeaders)
    app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
    return app


class SecurityHeaders:
    """Adds the Content-Security-Policy and friends to every HTTP response. A plain ASGI
    middleware: Starlette's ``BaseHTTPMiddleware`` streams each response through an extra
    task, about a millisecond a request on this kind of machine."""

    HEADERS = [
        # the replay iframe is viser on another loopback port; nothing else loads from outside
        (b"content-security-policy", b"default-src 'self'; img-src 'self' data: blob:; "
         b"style-src 'self' 'unsafe-inline'; frame-src http://127.0.0.1:* http://localhost:*; "
         b"connect-src 'self' ws: wss:; object-src 'none'; base-uri 'none'; "
         b"frame-ancestors 'self'"),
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
