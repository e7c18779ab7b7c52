"""The frontend's pages with their shared head: every page's ``<!-- shared head -->`` line is
replaced by ``frontend/_head.html`` (charset, viewport, icon, the app's style sheet), so the
head is written once and no build step rewrites the pages."""

from __future__ import annotations

from pathlib import Path

from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.responses import Response
from starlette.types import Scope

MARKER = "<!-- shared head -->"


def page(path: Path) -> HTMLResponse:
    """An HTML page of the frontend with the shared head in place of its marker."""
    head = (path.parent / "_head.html").read_text(encoding="utf-8").strip()
    text = path.read_text(encoding="utf-8")
    return HTMLResponse(text.replace(MARKER, head, 1), headers={"cache-control": "no-cache"})


class Pages(StaticFiles):
    """The frontend folder as static files; its HTML files through :func:`page`."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        response = await super().get_response(path, scope)
        if isinstance(response, FileResponse) and str(response.path).endswith(".html"):
            return page(Path(response.path))
        return response
