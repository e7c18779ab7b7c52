"""The frontend's own checks: eslint, the shared head on every page, one home per helper."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest
from helpers import local_client

from prepare.api import create_app
from prepare.api._pages import MARKER
from prepare.settings import REPO_ROOT

FRONTEND = REPO_ROOT / "frontend"
PAGES = sorted(p.name for p in FRONTEND.glob("*.html") if not p.name.startswith("_"))
ESLINT = FRONTEND / "node_modules" / ".bin" / "eslint"


@pytest.mark.skipif(
    not ESLINT.exists() or not shutil.which("node"),
    reason="eslint is installed by the frontend's npm ci (./dev test runs it); not here",
)
@pytest.mark.slow
def test_eslint_finds_nothing_in_the_apps_modules():
    done = subprocess.run(
        [str(ESLINT), "--max-warnings", "0", "."],
        cwd=FRONTEND,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("name", PAGES)
def test_every_page_is_served_with_the_shared_head_once(settings, name):
    client = local_client(create_app(settings))
    r = client.get(f"/{name}")
    assert r.status_code == 200
    html = r.text
    assert MARKER not in html
    head = html.split("</head>")[0]
    assert len(re.findall(r'<meta name="viewport"', head)) == 1, name
    assert len(re.findall(r"<meta charset=", head)) == 1, name
    assert "<title>" in head


def test_the_pages_write_only_their_own_head():
    """Charset, viewport, icon and the app's style sheet live in _head.html alone (the docs
    page keeps Swagger UI's styles and none of the app's, so it writes its own)."""
    for name in PAGES:
        text = (FRONTEND / name).read_text()
        if name == "docs.html":
            assert 'name="viewport"' in text
            continue
        assert text.count(MARKER) == 1, name
        assert "<meta charset" not in text and 'name="viewport"' not in text, name


def test_the_deep_link_serves_the_review_page_with_its_head(settings):
    client = local_client(create_app(settings))
    html = client.get("/runs/1?t=5").text
    assert "<title>Review" in html and 'name="viewport"' in html and MARKER not in html


def test_query_and_element_helpers_have_one_home():
    """``$`` and ``el`` are defined in dom.js only; the API client in api.js only."""
    for path in FRONTEND.glob("*.js"):
        text = path.read_text()
        if path.name != "dom.js":
            assert not re.search(r"^(export )?const \$ =", text, re.M), path.name
            assert "function el(" not in text, path.name
        if path.name != "api.js":
            assert "function api(" not in text, path.name
