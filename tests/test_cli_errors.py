"""Bad input, table-driven through the CLI: exactly one line on stderr, naming the flag or
file, no traceback, exit status 2, nothing written to stdout, and the finished run that sits
in the same runs dir byte for byte intact (no new folders beside it either)."""

from __future__ import annotations

import hashlib
import importlib.util
import sys

import pytest

from svmix.cli import main

QUICK = ["--horizon", "20", "--no-progress", "--no-tensorboard", "--episodes", "1",
         "--test-episodes", "2"]


def _digest(root):
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A runs dir holding one finished run, a plain file, an empty folder."""
    base = tmp_path_factory.mktemp("cli-errors")
    runs = base / "runs"
    assert main(["train", "--runs-dir", str(runs), *QUICK]) == 0
    (base / "afile").write_text("not a folder\n")
    (base / "empty").mkdir()
    return {"base": base, "runs": runs,
            "run": runs / "figureeight1-v2" / "svmix" / "seed0"}


@pytest.fixture
def no_sumo(monkeypatch):
    """SUMO uninstalled, as far as this process can tell."""
    real = importlib.util.find_spec

    def find_spec(name, *args, **kwargs):
        return None if name in ("libsumo", "sumo") else real(name, *args, **kwargs)
    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    monkeypatch.setitem(sys.modules, "libsumo", None)
    for mod in [m for m in sys.modules if m == "svmix.sumo" or m.startswith("svmix.sumo.")]:
        monkeypatch.delitem(sys.modules, mod)


# (argv with {runs} {run} {file} {empty} {base} placeholders, words the line must contain,
#  needs SUMO missing)
CASES = [
    (["train", "--runs-dir", "{runs}", "--seed", "-1"], ["--seed", "-1"], False),
    (["train", "--runs-dir", "{runs}", "--threads", "0"], ["--threads"], False),
    (["train", "--runs-dir", "{runs}", "--episodes", "x"], ["--episodes"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--shift", "bogus"], ["bogus"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--scenario", "nosuch"], ["nosuch"],
     False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--set", "rl_protected=1"],
     ["--set", "rl_protected=1", "bool"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--set", "human_noise_std=0"],
     ["--set", "human_noise_std is not a variant of figureeight1-v2", "rl_protected"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--scenario", "merge1-v9"],
     ["merge1-v9", "merge1-v1, merge1-v2"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--set", "nosuchfield=3"],
     ["--set", "nosuchfield"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--set", "rl_protected"],
     ["--set", "FIELD=VALUE"], False),
    (["train", "--runs-dir", "{runs}", "--overwrite", "--backend", "sumo"],
     ["sumo", "pip install"], True),
    (["train", "--runs-dir", "{runs}", *QUICK], ["already exists", "--overwrite"], False),
    (["train", "--runs-dir", "{runs}", "--resume", "--overwrite"], ["--resume", "--overwrite"],
     False),
    (["train", "--runs-dir", "{runs}", "--resume", "--seed", "7"], ["cannot resume"], False),
    (["train", "--runs-dir", "{file}/runs"], ["--runs-dir", "afile"], False),
    (["train", "--runs-dir", "{runs}", "--config", "{base}/nope.yaml"], ["--config"], False),
    (["train", "--runs-dir", "{runs}", "--config", "{file}"], ["--config", "run config"],
     False),
    (["eval", "--run", "{empty}"], ["--run", "config.yaml"], False),
    (["eval", "--run", "{run}", "--checkpoint", "latest", "--episodes", "0"], ["--episodes"],
     False),
    (["eval", "--run", "{run}", "--backend", "sumo"], ["pip install"], True),
    (["eval", "--run", "{run}", "--scenario", "merge1"],
     ["--scenario merge1", "another version of figureeight1"], False),
    (["eval", "--run", "{run}", "--scenario", "figureeight9"], ["figureeight9", "unknown"],
     False),
    (["baseline", "--backend", "sumo"], ["sumo", "pip install"], True),
    (["baseline", "--seed", "-1"], ["--seed"], False),
    (["render", "--backend", "sumo", "--out", "{base}/a.gif"], ["pip install"], True),
    (["render", "--out", "{file}/a.gif"], ["--out", "afile"], False),
    (["render", "--run", "{empty}", "--out", "{base}/a.gif"], ["--run"], False),
    (["parity"], ["sumo", "pip install", "--backends native"], True),
    (["bench", "--backend", "sumo", "--steps", "1", "--batch", "1"], ["sumo"], True),
    (["report", "{empty}", "--out", "{base}/rep"], ["no runs"], False),
    (["report", "{runs}", "--out", "{file}/rep"], ["--out", "afile"], False),
    (["sweep", "--scenarios", "figureeight1", "--algos", "idm", "--seeds", "1", "--episodes",
      "1", "--runs-dir", "{file}/s"], ["--runs-dir"], False),
    (["reproduce", "--dry-run", "--runs-dir", "{file}/s"], ["--runs-dir"], False),
    (["reproduce", "--dry-run", "--algos", "vdn,ppo", "--runs-dir", "{base}/r"],
     ["--algos", "ppo"], False),
    (["reproduce", "--dry-run", "--study", "sgnn", "--algos", "qmix", "--runs-dir",
      "{base}/r"], ["--algos", "SVMIX only"], False),
]


@pytest.mark.parametrize("argv,words,sumo_missing", CASES,
                         ids=[" ".join(c[0][:4]) for c in CASES])
def test_bad_input_is_one_line(world, request, capsys, argv, words, sumo_missing):
    if sumo_missing:
        request.getfixturevalue("no_sumo")
    subs = {"runs": world["runs"], "run": world["run"], "file": world["base"] / "afile",
            "empty": world["base"] / "empty", "base": world["base"]}
    argv = [a.format(**subs) for a in argv]
    before = _digest(world["base"])
    capsys.readouterr()
    rc = main(argv)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert out == "" and "Traceback" not in err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"svmix {argv[0]}: error: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert _digest(world["base"]) == before  # the old run, byte for byte; nothing new
    assert sorted(p.name for p in world["base"].iterdir()) == ["afile", "empty", "runs"]
