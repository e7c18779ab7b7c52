"""Docs run: the README's reference sections are generated from the code and must match it."""

import importlib.util
import re

from prepare.cli import _parser
from prepare.settings import REPO_ROOT

# the generator is a developer tool beside the package (tools/), loaded from its file
_spec = importlib.util.spec_from_file_location("docs_tool", REPO_ROOT / "tools" / "docs.py")
assert _spec and _spec.loader
_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_docs)

README = (REPO_ROOT / "README.md").read_text()


def test_readme_reference_sections_are_current():
    assert _docs.render(README) == README, "run ./dev docs to regenerate the README sections"


def test_readme_shows_the_two_commands_and_ci_runs_the_test_one():
    assert "./dev start" in README and "./dev test" in README
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    assert re.search(r"^\./dev test$", ci, re.M)


def test_every_cli_command_is_in_the_readme():
    import argparse

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name in sub.choices:
        assert f"### `prepare {name}`" in README


def test_every_api_route_is_in_the_readme(settings):
    from prepare.api import create_app

    paths = create_app(settings).openapi()["paths"]
    assert len(paths) > 10
    for path in paths:
        assert f"`{path}" in README or f" {path}`" in README or f"{path}`" in README, path
