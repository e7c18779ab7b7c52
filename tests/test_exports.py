"""The public surface is pinned: a change to it is a deliberate change to this test."""

import importlib
import inspect
import pkgutil
from pathlib import Path
from types import ModuleType

import prepare

PINNED = Path(__file__).with_name("public_api.txt")


def _public_modules() -> list[ModuleType]:
    """Every module of the package that declares an ``__all__`` (the CLI entry point aside:
    importing it runs the CLI)."""
    names = [i.name for i in pkgutil.walk_packages(prepare.__path__, "prepare.")]
    found = [importlib.import_module(n) for n in ["prepare", *names] if n != "prepare.__main__"]
    return [m for m in found if hasattr(m, "__all__")]


def test_the_public_names_are_those_pinned_in_public_api_txt():
    """The surface is read from the code (every ``__all__`` of the package), not copied into
    this test: a name added or dropped must be added or dropped in tests/public_api.txt."""
    surface = {f"{m.__name__}.{name}" for m in _public_modules() for name in m.__all__}
    lines = PINNED.read_text().splitlines()
    pinned = {line for line in lines if line and not line.startswith("#")}
    assert sorted(surface - pinned) == [], "public now, not in tests/public_api.txt"
    assert sorted(pinned - surface) == [], "in tests/public_api.txt, no longer public"


def test_every_public_name_exists_and_every_public_class_and_function_has_a_docstring():
    for module in _public_modules():
        assert len(set(module.__all__)) == len(module.__all__), module.__name__
        for name in module.__all__:
            obj = getattr(module, name)  # AttributeError: __all__ names what is not there
            if inspect.isclass(obj) or inspect.isfunction(obj):
                # a public class or function without its own docstring fails (not inherited)
                assert (obj.__doc__ or "").strip(), f"{module.__name__}.{name} has no docstring"


def test_doctests_run():
    import doctest

    import prepare.detect as detect
    import prepare.ingest as ingest
    import prepare.robot.joints as joints

    for module in (joints, ingest, detect):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0


def test_csv_cells_that_a_spreadsheet_would_run_are_quoted_and_come_back(db, tmp_path, make_mcap):
    """An annotator's comment =HYPERLINK(...) and names starting with = + - @ are exported
    with a leading quote (OWASP's rule) and imported back without it: the round trip gives
    the same labels. Numbers stay numbers; a 100 KB annotator name is refused at import."""
    import csv
    import io

    import pytest

    from prepare.csvcells import restore, safe
    from prepare.errors import BadLabel
    from prepare.ingest import ingest_file
    from prepare.review import LabelIn, current_labels, export, import_csv, submit
    from prepare.settings import Settings

    assert [safe(x) for x in ("=1+1", "+1", "-x", "@a", "\tx", "ok", -5)] == [
        "'=1+1",
        "'+1",
        "'-x",
        "'@a",
        "'\tx",
        "ok",
        -5,
    ]
    assert restore("'=1+1") == "=1+1" and restore("'quoted") == "'quoted"
    s = Settings(data_dir=tmp_path / "data")
    run = ingest_file(db, s, make_mcap()).run
    a = run.start_ns
    evil = '=HYPERLINK("http://evil.example/steal?"&A2,"Open log")'
    rows = "".join(
        f"{run.id},{a + k * 10**9},{a + (k + 1) * 10**9},no_slip,{name}\n"
        for k, name in enumerate(["=cmd", "+sum", "-minus", "@at"])
    )
    assert import_csv(db, "run_id,start_ns,end_ns,verdict,annotator\n" + rows)["imported"] == 4
    submit(
        db,
        LabelIn(
            "unsure",
            free_range=True,
            run_id=run.id,
            start_ns=a + 5 * 10**9,
            end_ns=a + 6 * 10**9,
            comment=evil,
        ),
        annotator="ann",
    )
    export(db, "csv", tmp_path / "l.csv")
    text = (tmp_path / "l.csv").read_text()
    cells = [c for r in csv.reader(io.StringIO(text)) for c in r]
    assert not any(c.startswith(("=", "+", "@")) for c in cells)
    assert "'=cmd" in cells and "'" + evil in cells
    before = sorted(x["annotator"] for x in current_labels(db) if x["role"] == "import")
    db.execute("DELETE FROM label_events")
    import_csv(db, text)
    assert sorted(x["annotator"] for x in current_labels(db) if x["role"] == "import") == sorted(
        before + ["ann"]
    )
    # comments come back too (an export imported into a fresh instance once lost all), and a
    # second import of the same file adds nothing
    assert [x["comment"] for x in current_labels(db) if x["annotator"] == "ann"] == [evil]
    assert import_csv(db, text)["imported"] == 0
    # the role import decides what is final; the export's role and time are kept beside it
    back = next(x for x in current_labels(db) if x["annotator"] == "ann")
    assert back["role"] == "import" and back["provenance"]["role"] == "annotator"
    assert back["provenance"]["created_at"].startswith("20")
    # every text cell in double quotes: a spreadsheet that splits on ";" keeps the quoted
    # comment one cell, so "=cmd" never starts a cell of its own
    semi = "note;=cmd|'/C calc'!A0"
    db.execute("UPDATE label_events SET comment = ? WHERE annotator = 'ann'", [semi])
    export(db, "csv", tmp_path / "m.csv")
    line = next(x for x in (tmp_path / "m.csv").read_text().splitlines() if "calc" in x)
    assert "\"note;=cmd|'/C calc'!A0\"" in line and '"ann"' in line, line
    with pytest.raises(BadLabel, match="an annotator name of 100000 characters"):
        import_csv(
            db,
            "run_id,start_ns,end_ns,verdict,annotator\n"
            f"{run.id},{a},{a + 1},no_slip,{'x' * 100000}\n",
        )


def test_what_one_package_imports_from_another_is_in_its_all():
    """Derived, not copied: a name another package takes from ``prepare.x`` is part of
    ``prepare.x``'s public API, so it must be in its ``__all__`` (a private helper that other
    packages use is an API nobody declared)."""
    import ast
    from pathlib import Path

    root = Path(prepare.__file__).parent
    undeclared = []
    for path in root.rglob("*.py"):
        own = path.relative_to(root).parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.module):
                continue
            parts = node.module.split(".")
            if parts[0] != "prepare" or len(parts) != 2 or parts[1] == own:
                continue
            module = importlib.import_module(node.module)
            public = getattr(module, "__all__", None)
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                is_module = hasattr(module, "__path__") and importlib.util.find_spec(submodule)
                if public is not None and alias.name not in public and not is_module:
                    undeclared.append(f"{path.relative_to(root)}: {submodule}")
    assert undeclared == []
