"""Committed documentation and reports name no absolute path of the machine that made them."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ABSOLUTE = re.compile(r"(?<![\w.:/])/(work|root|home|tmp|Users)/")


def test_docs_and_reports_name_no_absolute_path():
    try:
        files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "*.md", "*.csv"],
                               capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    bad = [f"{f}:{i}" for f in files if (ROOT / f).is_file()
           for i, line in enumerate((ROOT / f).read_text(errors="ignore").splitlines(), 1)
           if ABSOLUTE.search(line)]
    assert not bad, bad
