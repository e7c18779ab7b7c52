"""The house flows one way: every module imports only from its own floor and those below;
the stages stand in pipeline order (only jobs, api and cli cross them)."""

import ast
import re
from pathlib import Path

import prepare

# Every module of the package, floor by floor: a module imports only from its own floor and
# those below it (lazy imports count). The stages follow the pipeline; under them the parts
# they share, over them the shells. A new module must be given a floor here.
FLOORS = [
    ["errors", "records", "roles", "_progress", "_wal", "csvcells", "calibration"],
    ["settings", "_passwords", "_holders", "_checks", "__init__"],
    ["db", "_damage"],
    ["robot"],
    ["ingest"],
    ["simulate"],
    ["detect"],
    ["review"],
    ["replay"],
    ["footcue"],
    ["features"],
    ["train"],
    ["models"],
    ["predict"],
    ["stats"],
    ["auth"],
    ["jobs"],
    ["api"],
    ["cli", "__main__"],
]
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


def _floor(module: str) -> int:
    """The floor of ``prepare.x`` or ``prepare.x.y``: that of ``x``."""
    part = module.split(".")[1] if "." in module else "__init__"
    found = [k for k, floor in enumerate(FLOORS) if part in floor]
    assert found, f"{module} has no floor in tests/test_layers.py FLOORS"
    return found[0]


def test_every_module_imports_only_its_floor_and_those_below():
    known = _modules()
    bad = []
    for name, path in known.items():
        for used in _import_edges(path, known):
            if used != "prepare" and _floor(used) > _floor(name):
                bad.append(f"{name} imports {used}")
    assert bad == []


def test_the_stages_stand_in_pipeline_order_on_the_floors():
    """The floors keep the brief's pipeline: a stage never imports a later one."""
    floors = [_floor(f"prepare.{stage}") for stage in ORDER]
    assert floors == sorted(floors) and len(set(floors)) == len(floors)
    assert all(_floor(f"prepare.{shell}") > max(floors) for shell in ("jobs", "api", "cli"))


def _modules() -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _import_edges(path: Path, known: dict[str, Path]) -> set[str]:
    """The package's modules ``path`` imports, at any depth of the file (lazy imports count:
    a cycle through a function's import is still a cycle of the design)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                out.add(sub if sub in known else node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m in known}


def test_no_import_cycle():
    known = _modules()
    graph = {name: _import_edges(path, known) - {name} for name, path in known.items()}
    cycles, state = [], {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(trail[trail.index(nxt) :] + [nxt] if nxt in trail else [node, nxt])
            elif nxt not in state:
                visit(nxt, [*trail, nxt])
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert cycles == []


def test_no_module_imports_another_packages_private_module():
    bad, known = [], _modules()
    for name, path in known.items():
        own = name.split(".")[1] if name.count(".") >= 1 else ""
        for used in _import_edges(path, known):
            parts = used.split(".")
            private = any(p.startswith("_") and p != "__init__" for p in parts[2:])
            if private and parts[1] != own:
                bad.append(f"{name} imports {used}")
    assert bad == []


def test_no_route_runs_sql():
    """Routes parse, call the library and answer; the SQL lives in the stages."""
    bad = []
    for path in (ROOT / "api").glob("*.py"):
        text = path.read_text()
        for needle in ("db.execute(", "db.query(", "SELECT ", "INSERT ", "UPDATE ", "DELETE "):
            if needle in text:
                bad.append(f"api/{path.name}: {needle}")
    assert bad == []


def test_the_robot_side_predictor_imports_only_numpy_and_the_feature_modules():
    import subprocess
    import sys

    code = (
        "import sys; before = set(sys.modules); import prepare.predict.online; "
        "new = {m.split('.')[0] for m in set(sys.modules) - before}; "
        "print(sorted(new - set(sys.stdlib_module_names)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['numpy', 'prepare']", out.stdout + out.stderr
    direct = {
        m.split(".")[0] if not m.startswith("prepare.") else m
        for m in _import_edges(ROOT / "predict" / "online.py", _modules())
    }
    allowed = {"prepare.features", "prepare.footcue", "prepare.errors", "prepare.calibration"}
    assert direct <= allowed, direct


def _function_imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement inside a function of ``tree``."""
    out: list[ast.Import | ast.ImportFrom] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Import, ast.ImportFrom)) and sub not in out:
                    out.append(sub)
    return out


def test_every_import_inside_a_function_says_why_it_is_there():
    """An import inside a function keeps a library out of start-up (or out of the lean
    predictor); it says so in a comment on its line or above its group of imports, and it
    is not of a package the module already imports at its top."""
    bad = []
    for name, path in _modules().items():
        lines = path.read_text().splitlines()
        tree = ast.parse("\n".join(lines))
        top = {_package(n) for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))}
        for node in _function_imports(tree):
            k = node.lineno - 1
            while k > 0 and lines[k - 1].strip().startswith(("import ", "from ")):
                k -= 1  # the group's first import, whose comment speaks for the group
            own = lines[node.lineno - 1].partition("#")[2]
            above = lines[k - 1].strip() if k > 0 else ""
            comment = own or (above[1:] if above.startswith("#") else "")
            package = _package(node)
            if not WHY_LAZY.search(comment):
                bad.append(f"{name}:{node.lineno} has no comment saying why it is lazy")
            elif package in top and package != "prepare":
                bad.append(f"{name}:{node.lineno} imports {package}, already at the top")
    assert bad == []


# what a lazy import's comment must name: what it keeps out of start-up (of `prepare
# --help`, of the robot-side predictor), or that the library is optional
WHY_LAZY = re.compile(r"start-up|robot-side predictor|`prepare --help`|optional")


def _package(node: ast.Import | ast.ImportFrom) -> str:
    """The top-level package an import statement reads from."""
    if isinstance(node, ast.ImportFrom):
        return (node.module or "").split(".")[0]
    return node.names[0].name.split(".")[0]


def test_the_cli_and_the_app_start_without_the_heavy_libraries():
    """``prepare --help`` loads no library at all, and the web app none of the numeric,
    physics or model-file stacks: those load when a job or a replay needs them."""
    import subprocess
    import sys

    code = (
        "import sys; before = set(sys.modules); import {0}; "
        "new = {{m.split('.')[0] for m in set(sys.modules) - before}}; "
        "print(' '.join(sorted(new - set(sys.stdlib_module_names))))"
    )
    run = lambda m: subprocess.run(
        [sys.executable, "-c", code.format(m)], capture_output=True, text=True, check=True
    ).stdout.split()
    assert run("prepare.cli") == ["prepare"]
    heavy = {"sklearn", "imblearn", "scipy", "mujoco", "viser", "skl2onnx", "onnxruntime"}
    heavy |= {"skops", "pyarrow", "rosbags", "distributed", "PIL", "httpx", "uvicorn"}
    assert heavy & set(run("prepare.api")) == set()
