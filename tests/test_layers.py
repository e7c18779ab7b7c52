"""The stages flow one way: a stage never imports a later one (only jobs, api and cli cross)."""

import ast
from pathlib import Path

import prepare

ORDER = [
    "robot",
    "ingest",
    "simulate",
    "detect",
    "review",
    "replay",
    "train",
    "models",
    "predict",
    "stats",
]
ROOT = Path(prepare.__file__).parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n.split(".")[1] for n in names if n.startswith("prepare.") and n.count(".") >= 1}


def test_no_stage_imports_a_later_stage():
    bad = []
    for stage in ORDER:
        folder = ROOT / stage
        if not folder.is_dir():
            continue
        for path in folder.rglob("*.py"):
            for used in _imports(path):
                if (
                    used in ORDER
                    and ORDER.index(used) > ORDER.index(stage)
                    and not (stage == "stats")
                ):
                    bad.append(f"{path.relative_to(ROOT)} imports prepare.{used}")
                if used in ("api", "cli", "jobs"):
                    bad.append(f"{path.relative_to(ROOT)} imports the shell prepare.{used}")
    assert bad == []
