"""The house's one-declaration rules (issue 32): each constant, class and record is declared
in one module, and the routes take their user from one dependency, typed end to end."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import prepare

ROOT = Path(prepare.__file__).parent


def _declared(tree: ast.Module) -> list[str]:
    """The module-level constants (upper-case names) and classes a module declares itself
    (an import of one is no declaration)."""
    out = []
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            out.append(node.name)
        elif isinstance(node, ast.Assign):
            out += [t.id for t in node.targets if isinstance(t, ast.Name) and t.id.isupper()]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out += [node.target.id] if node.target.id.isupper() else []
    return out


def test_no_constant_or_class_is_declared_in_two_modules():
    where = defaultdict(list)
    for path in sorted(ROOT.rglob("*.py")):
        for name in _declared(ast.parse(path.read_text())):
            where[name].append(str(path.relative_to(ROOT)))
    twins = {name: paths for name, paths in where.items() if len(paths) > 1}
    assert twins == {}


def test_a_twin_would_be_found():
    tree = ast.parse("A_B = 1\nclass User: ...\nfrom x import C_D\nlower = 2\nE: int = 3\n")
    assert _declared(tree) == ["A_B", "User", "E"]


def _state_user_reads(tree: ast.Module) -> list[int]:
    """Lines that read ``<conn>.state.user`` (setting it is the access check's job)."""
    stores = {
        id(t) for node in ast.walk(tree) if isinstance(node, ast.Assign) for t in node.targets
    }
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and node.attr == "user"
        and isinstance(node.value, ast.Attribute)
        and node.value.attr == "state"
        and id(node) not in stores
    ]


def test_routes_take_the_user_from_their_role_dependency_and_nothing_is_cast():
    bad = []
    for path in sorted((ROOT / "api").glob("*.py")):
        text = path.read_text()
        tree = ast.parse(text)
        bad += [f"api/{path.name}:{line} reads state.user" for line in _state_user_reads(tree)]
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "cast":
                bad.append(f"api/{path.name}:{node.lineno} casts")
    assert bad == []


def test_the_user_is_the_auth_stage_s_record():
    from prepare.api import deps, schemas
    from prepare.auth import User

    assert schemas.User is User  # the API's response model is the stage's declaration
    for alias, rule in ((deps.Annotator, "annotator"), (deps.Lead, "lead"), (deps.Admin, "admin")):
        assert alias.__metadata__[0].dependency == deps.AccessRule(rule)
    reads = _state_user_reads(ast.parse("def f(request):\n    return request.state.user['id']\n"))
    assert reads == [2]
