"""What every subcommand shares: the user-error type and printing a result."""

from __future__ import annotations

import json
from typing import Any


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
