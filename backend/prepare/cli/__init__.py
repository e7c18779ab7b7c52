"""The ``prepare`` command: a thin shell over the library.

Each module of this package adds its sub-commands (``add_commands``): ``_serve``,
``_pipeline``, ``_data``, ``_models``, ``_admin``, in the order ``--help`` lists them.

Each subcommand parses its arguments, calls one library function and prints
the result; a :class:`~prepare.errors.PrepareError` becomes ``error: <reason>``
on stderr and exit status 1, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from prepare import __version__
from prepare.cli import _admin, _data, _models, _pipeline, _serve
from prepare.errors import PrepareError
from prepare.settings import Settings

COMMANDS: dict = {}
"""The function of each sub-command, filled as the parser is built."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="prepare",
        description="PrePARE Annotator: slip labels and slip predictors from "
        "legged-robot logs. Settings come from PREPARE_* environment variables "
        "(see `prepare settings`).",
    )
    p.add_argument("--version", action="version", version=f"prepare {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (_serve, _pipeline, _data, _models, _admin):
        module.add_commands(sub, COMMANDS)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        settings = Settings.from_env()
        return COMMANDS[args.command](args, settings)
    except PrepareError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        return 1
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
