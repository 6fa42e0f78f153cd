"""What every subcommand shares: the user-error type and printing a result."""

from __future__ import annotations

import argparse
import json
from typing import Any


class OneLineParser(argparse.ArgumentParser):
    """argparse's errors as one line, ``svmix <command>: error: ...``, exit status 2 (the
    usage block it prints by default buries the message; --help still shows it)."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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
