"""Generate the README's reference sections from the code (``./dev docs``); a test checks them.

A developer tool, not part of the package: ``python tools/docs.py --write README.md``.

Sections sit between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` markers.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import sys
from pathlib import Path

from prepare.settings import settings_help


def cli_reference() -> str:
    from prepare.cli import _parser

    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal: fix it for stable docs
    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parts = ["```text", _help(parser), "```"]
    for name, p in sub.choices.items():
        parts += ["", f"### `prepare {name}`", "", "```text", _help(p), "```"]
    return "\n".join(parts)


def _help(parser: argparse.ArgumentParser) -> str:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        parser.print_help()
    return out.getvalue().rstrip()


# What the diagram says of each default, by its name in the code: a new default without a
# line here fails `./dev docs` (and so the docs test), instead of leaving the diagram behind
DETECTOR_WORDS = {
    "stance": ("stance feet", "ground speed"),
    "combined": ("combined", "score"),
    "kinematic": ("kinematic", "score"),
    "paper": ("isolation", "forest"),
}
MODEL_WORDS = {
    "hgb": "boosting",
    "rf_smote": "SMOTE, RF",
    "rf_weighted": "weighted RF",
}


def pipeline_diagram() -> str:
    """The README's pipeline, with the defaults a newcomer meets: the settings' detector,
    the automatic retraining's model family, the predictor's threshold rule."""
    from prepare.settings import Settings
    from prepare.train import PRESETS

    settings = Settings()
    detector = DETECTOR_WORDS[settings.detector]
    model = MODEL_WORDS[PRESETS[settings.train_preset].model]
    rows = [
        ("log files", "ingest", "detect", "review / replay", "train", "models", "predict (robot)"),
        (
            "MCAP, .bag,",
            "36 signals",
            detector[0],
            "annotators confirm",
            "time-delay",
            "ONNX,",
            "calibrated p_slip",
        ),
        (
            ".db3, CSV",
            "two clocks",
            detector[1],
            "slips in the browser",
            "embedding,",
            "skops,",
            "> card's threshold",
        ),
        ("", "", "-> items", "", model, "card", "-> safe gait 60 s"),
    ]
    widths = (14, 12, 14, 21, 13, 10)  # the last column runs on
    lines = [" " + " ──> ".join(rows[0])]
    for row in rows[1:]:
        assert all(len(c) < w for c, w in zip(row, widths)), row  # a longer word: widen
        lines.append(" " + "".join(c.ljust(w) for c, w in zip(row, widths)) + row[-1])
    return "\n".join(["```text", *(line.rstrip() for line in lines), "```"])


def _floors() -> list[list[str]]:
    """The package's floors as tests/test_layers.py declares them: the one plan of the house,
    which the layers test holds the imports to and the Layout follows."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tests" / "test_layers.py"
    spec = importlib.util.spec_from_file_location("test_layers", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.FLOORS


def layout() -> str:
    """backend/prepare, entry by entry: each module's or package's docstring's first
    paragraph, and a package's modules, so that the Layout cannot fall behind the code."""
    import ast
    import textwrap

    import prepare

    root = Path(prepare.__file__).parent
    order = [f"{n}.py" if (root / f"{n}.py").is_file() else n for f in _floors() for n in f]
    found = {p.name for p in root.iterdir() if p.suffix == ".py" or (p / "__init__.py").is_file()}
    if found != set(order):
        raise ValueError(
            f"tests/test_layers.py FLOORS lacks {sorted(found - set(order))} "
            f"and names {sorted(set(order) - found)} that are gone"
        )
    lines = ["backend/prepare/   the Python package, floor by floor (tests/test_layers.py)"]
    for name in order:
        path = root / name
        source = (path / "__init__.py") if path.is_dir() else path
        doc = ast.get_docstring(ast.parse(source.read_text())) or "python -m prepare"
        text = " ".join(doc.split("\n\n")[0].split())
        if path.is_dir():
            subs = sorted(p.name for p in path.glob("*.py") if p.name != "__init__.py")
            text += f" [{', '.join(subs)}]" if subs else ""
        label = name + ("/" if path.is_dir() else "")
        wrapped = textwrap.wrap(text, 100 - 19, break_on_hyphens=False)
        lines.append(f"  {label:<16} {wrapped[0]}")
        lines += [" " * 19 + more for more in wrapped[1:]]
    return "\n".join(["```text", *lines, "```"])


SECTIONS = {
    "settings": settings_help,
    "cli": cli_reference,
    "pipeline": pipeline_diagram,
    "layout": layout,
}


def render(text: str) -> str:
    for name, make in SECTIONS.items():
        pattern = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
        if not pattern.search(text):
            raise ValueError(
                f"the README has no <!-- BEGIN {name} --> ... <!-- END {name} --> section"
            )
        text = pattern.sub(_between(make()), text)
    return text


def _between(body: str):
    """A re.sub replacement that puts ``body`` between the section's markers (a function, so
    that backslashes in the body stay as they are)."""

    def replace(m: re.Match[str]) -> str:
        return f"{m.group(1)}{body}\n{m.group(2)}"

    return replace


def main(argv: list[str] | None = None) -> int:
    args = argparse.ArgumentParser(prog="python tools/docs.py")
    args.add_argument("--write", type=Path, required=True, help="the README to update in place")
    ns = args.parse_args(argv)
    ns.write.write_text(render(ns.write.read_text()))
    print(f"updated {ns.write}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
