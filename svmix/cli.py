"""The `svmix` command. Each subcommand lives in its own module under svmix/commands/ and
registers itself through `add_parser(subparsers)`; this file only wires them together."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any

# (module, subcommand) in the order `svmix --help` lists them. A module that is missing is
# skipped, so a partial install still has a working CLI.
_COMMANDS = [
    "train", "eval", "baseline", "render", "bench", "sweep", "reproduce", "report", "parity",
]


class CLIError(Exception):
    """A user error: printed as one line, exit status 2, no traceback."""


def emit(result: dict[str, Any], as_json: bool, text: str) -> None:
    """Print a command's result: one JSON object with --json, else the human text."""
    if as_json:
        print(json.dumps(result, default=_jsonable))
    else:
        print(text)


def _jsonable(o: Any) -> Any:
    try:
        import numpy as np
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(o)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="svmix", description="SVMIX and baselines on Flow's Figure Eight and Merge.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        try:
            mod = importlib.import_module(f"svmix.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"svmix.commands.{name}":
                continue
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (CLIError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"svmix {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"svmix {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
