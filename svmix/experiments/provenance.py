"""Where a run came from: versions, the source tree's commit, the command line, the host.

Recorded in config.yaml (at the start) and summary.json (with the end time), so a result can
be traced to the code and libraries that made it. Every lookup is best effort: a missing git
or library gives ``None``, never an error.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import shlex
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

_LIBRARIES = {"torch": "torch", "numpy": "numpy", "numba": "numba", "sumo": "eclipse-sumo",
              "libsumo": "libsumo"}


def now() -> str:
    """UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def command_line(argv: list[str] | None = None) -> str:
    """The command as a shell would take it back: `svmix train --seed 3 ...`."""
    args = sys.argv[1:] if argv is None else argv
    return " ".join(shlex.quote(a) for a in ["svmix", *args])


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def git_state(where: Path | None = None) -> dict[str, Any]:
    """{'commit': sha or None, 'dirty': bool or None} of the tree holding the svmix package."""
    where = where or Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if sha.returncode != 0:
            return {"commit": None, "dirty": None}
        st = subprocess.run(["git", "-C", str(where), "status", "--porcelain",
                             "--untracked-files=no"], capture_output=True, text=True, timeout=10)
        return {"commit": sha.stdout.strip(),
                "dirty": bool(st.stdout.strip()) if st.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def collect(argv: list[str] | None = None) -> dict[str, Any]:
    """The provenance block of a run started now by the command ``argv``."""
    from ..version import __version__
    return {
        "svmix_version": __version__,
        **{f"git_{k}": v for k, v in git_state().items()},
        "python": platform.python_version(),
        **{k: _version(d) for k, d in _LIBRARIES.items()},
        "command": command_line(argv),
        "started_utc": now(),
        "host_cpus": os.cpu_count(),
        "platform": platform.platform(),
    }
