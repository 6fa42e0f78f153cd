"""The `svmix` command. Each subcommand lives in its own module under svmix/commands/ and
registers itself through `add_parser(subparsers)`; this file only wires them together."""

from __future__ import annotations

import argparse
import importlib
import sys

# Re-exported for callers of svmix.cli; subcommands import them from svmix.commands.common,
# which does not import this module back.
from .commands.common import CLIError, OneLineParser, emit  # noqa: F401

# (module, subcommand) in the order `svmix --help` lists them. A module that is missing is
# skipped, so a partial install still has a working CLI.
_COMMANDS = [
    "train", "population", "eval", "baseline", "render", "bench", "sweep", "reproduce", "report",
    "parity", "flow_table", "benchmarks",
]


def _user_errors() -> tuple[type[BaseException], ...]:
    """Errors that are the user's to fix: one line, exit status 2. OSError covers unwritable
    folders and missing files, ImportError a missing optional extra. SVMIX_TRACEBACK=1 shows
    the traceback instead (for bug reports)."""
    from .backends import BackendUnavailable
    return (CLIError, ValueError, OSError, ImportError, BackendUnavailable)


def build_parser() -> argparse.ArgumentParser:
    from .version import __version__
    parser = OneLineParser(
        prog="svmix", description="SVMIX and baselines on Flow's Figure Eight and Merge.")
    parser.add_argument("--version", action="version", version=f"svmix {__version__}")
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


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in text:
        text = f"{text}: {exc.filename}"
    return text


def main(argv: list[str] | None = None) -> int:
    import os
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:  # without importing every subcommand (torch) first
        from .version import __version__
        print(f"svmix {__version__}")
        return 0
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a one-line usage error
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    args._argv = argv
    try:
        return int(args.func(args) or 0)
    except _user_errors() as exc:
        if os.environ.get("SVMIX_TRACEBACK"):
            raise
        print(f"svmix {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        detail = f": {exc}" if str(exc) else ""
        print(f"svmix {args.command}: interrupted{detail}", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
