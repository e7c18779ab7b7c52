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


def _luminance(colour: str) -> float:
    rgb = [int(colour[i : i + 2], 16) / 255 for i in (1, 3, 5)]
    lin = [c / 12.92 if c <= 0.03928 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]


def _contrast(a: str, b: str) -> float:
    la, lb = sorted((_luminance(a), _luminance(b)), reverse=True)
    return (la + 0.05) / (lb + 0.05)


def _js_object(name: str) -> dict[str, str]:
    text = (FRONTEND / "plots.js").read_text()
    body = re.search(rf"export const {name} = \{{([^}}]*)\}}", text)
    assert body, f"plots.js has no {name}"
    return dict(re.findall(r'(\w+): "(#[0-9a-fA-F]{6})"', body.group(1)))


def test_the_review_plots_marks_and_leg_colours_can_be_told_apart():
    marks = _js_object("MARKS")
    # the stance strip has a band of its own under the track, which the slip bands do not
    # reach (plots.js' shade): those two never meet, so only the item's lines are paired
    for a, b in (("item", "stance"), ("item", "slip")):
        assert _contrast(marks[a], marks[b]) >= 3, (a, b, _contrast(marks[a], marks[b]))
    legs = _js_object("LEG_COLORS")
    assert sorted(legs) == ["fl", "fr", "hl", "hr"]
    for leg, colour in legs.items():  # the legs' names in the key are text in these colours
        assert _contrast(colour, "#ffffff") >= 4.5, (leg, colour)
    html = (FRONTEND / "review.html").read_text()
    for leg, colour in legs.items():  # the key's words use the plots' colours
        assert f'style="color:{colour}">{leg.upper()}<' in html, leg


def test_the_password_page_states_the_rule_the_server_enforces():
    from prepare.auth import MIN_PASSWORD

    html = (FRONTEND / "login.html").read_text()
    assert f'minlength="{MIN_PASSWORD}"' in html
    assert f"({MIN_PASSWORD} characters" in html
    assert re.findall(r"\((\d+) characters", html) == [str(MIN_PASSWORD)]


def test_the_pages_share_one_vocabulary_with_the_backend():
    """Spot's legs and signal kinds, and a job's finished statuses, are written once in the
    frontend (robot.js, api.js) and equal the backend's."""
    from prepare.jobs import TERMINAL
    from prepare.robot import KINDS, LEGS

    robot = (FRONTEND / "robot.js").read_text()
    legs = re.search(r"export const LEGS = \[([^\]]*)\]", robot).group(1)
    assert tuple(re.findall(r'"(\w+)"', legs)) == LEGS
    kinds = re.search(r"export const KINDS = (.*);", robot).group(1)
    assert tuple(re.findall(r'\["(\w+)", "', kinds)) == KINDS
    finished = re.search(r"export const FINISHED = \[([^\]]*)\]", (FRONTEND / "api.js").read_text())
    assert tuple(re.findall(r'"(\w+)"', finished.group(1))) == TERMINAL
    for path in FRONTEND.glob("*.js"):
        text = path.read_text()
        if path.name != "robot.js":
            assert "const LEGS =" not in text and "const KINDS =" not in text, path.name
        if path.name != "api.js":
            assert '"done", "failed", "cancelled"' not in text, path.name


def test_the_review_page_declares_its_state_whole():
    """Every field review.js reads or sets on its one state object is in its declaration
    (issue 32: fields were added later, and two lived outside it)."""
    text = (FRONTEND / "review.js").read_text()
    body = re.search(r"^const state = \{\n(.*?)^\};", text, re.S | re.M).group(1)
    declared = set(re.findall(r"(\w+):", re.sub(r"//[^\n]*", "", body)))
    used = set(re.findall(r"\bstate\.(\w+)", text))
    assert used <= declared, sorted(used - declared)
    assert not re.search(r"^let \w+", text, re.M), "page state outside the state object"


def test_the_review_page_draws_only_through_render():
    """A handler changes the state and calls render(); only render() calls the draw
    functions, so no change can be followed by the wrong one (issue 32)."""
    text = (FRONTEND / "review.js").read_text()
    body = re.search(r"^function render\(\) \{\n(.*?)^\}", text, re.S | re.M).group(1)
    draws = set(re.findall(r"^function (draw\w+)\(", text, re.M))
    assert {"drawLabel", "drawCursor", "drawPlayback", "drawEvidence"} <= draws
    rest = text.replace(body, "")
    called = re.findall(r"(?<!function )\b(draw[A-Z]\w*)\(", rest)
    assert set(called) <= {"drawSpans"}, called  # drawLabel draws the span list
    assert set(re.findall(r"\b(draw[A-Z]\w*)\b", body)) == draws - {"drawSpans"}
    assert not re.search(r"\bshow[A-Z]\w*\(", text), "a show*() helper outside render()"


def test_the_upload_forms_robots_are_the_known_robots():
    from prepare.robot import ROBOTS

    html = (FRONTEND / "index.html").read_text()
    select = re.search(r'<select id="upload-robot".*?</select>', html, re.S)
    assert select is not None
    options = re.findall(r'<option value="([^"]*)">([^<]*)</option>', select.group(0))
    assert options[0][0] == ""  # the default: the log's joint names pick the robot
    assert dict(options[1:]) == {name: d.display for name, d in ROBOTS.items()}


def test_the_stance_strip_stands_3_to_1_from_every_leg_colour():
    """The stance strip against each leg's track colour (the dark strip of before was
    1.14-1.26:1, so a track at 0 m/s vanished into it)."""
    stance = _js_object("MARKS")["stance"]
    legs = _js_object("LEG_COLORS")
    assert set(legs) == {"fl", "fr", "hl", "hr"}
    for leg, colour in legs.items():
        assert _contrast(stance, colour) >= 3.0, (leg, colour, stance)
