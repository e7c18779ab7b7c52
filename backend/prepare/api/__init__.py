"""The HTTP API: ``create_app(settings)`` builds the FastAPI app; no module globals."""

from __future__ import annotations

import contextlib
from typing import Any

from fastapi import Depends, FastAPI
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

    @app.middleware("http")
    async def security_headers(request, call_next):
        response = await call_next(request)
        # the replay iframe is viser on another loopback port; nothing else loads from outside
        response.headers.setdefault(
            "Content-Security-Policy", "default-src 'self'; img-src 'self' data: blob:; "
            "style-src 'self' 'unsafe-inline'; frame-src http://127.0.0.1:* http://localhost:*; "
            "connect-src 'self' ws: wss:; object-src 'none'; base-uri 'none'; "
            "frame-ancestors 'self'")
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "same-origin")
        return response

    app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
    return app
