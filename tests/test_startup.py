"""Fast start-up: `svmix --help` and every subcommand's --help build without importing
torch, and training does not import torch._dynamo. Each check runs in a fresh interpreter
(this test process has torch loaded already)."""

import csv
import json
import subprocess
import sys

import pytest

from svmix.commands import names

def _python(code: str, *args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


_HELP_EVERYWHERE = r"""
import contextlib, io, json, sys
import svmix.cli
parser = svmix.cli.build_parser()
after_build = sorted(m for m in ("torch", "numba") if m in sys.modules)
commands = sorted(parser._subparsers._group_actions[0].choices)
codes = {}
for argv in [["--help"], *[[c, "--help"] for c in commands]]:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        codes[" ".join(argv)] = (svmix.cli.main(argv), len(out.getvalue()))
print(json.dumps({"after_build": after_build, "commands": commands, "codes": codes,
                  "heavy": sorted(m for m in ("torch", "numba") if m in sys.modules)}))
"""


def test_every_help_builds_without_torch():
    r = _python(_HELP_EVERYWHERE)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {"train", "eval", "sweep", "reproduce", "report", "render", "baseline", "bench",
            "parity"} <= set(out["commands"])
    assert out["after_build"] == []  # the parser alone
    for argv, (code, printed) in out["codes"].items():
        assert code == 0 and printed > 200, argv  # a real help text was printed
    assert out["heavy"] == [], f"--help imported {out['heavy']}"


def test_python_m_svmix_help_imports_no_torch(tmp_path):
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "svmix", "train", "--help"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0 and "--algo" in r.stdout
    imported = {line.rsplit("|", 1)[-1].strip() for line in r.stderr.splitlines()
                if line.startswith("import time:")}
    assert "svmix.cli" in imported  # the check sees imports at all
    assert "torch" not in imported


def test_bad_algo_is_one_line():
    r = _python("import svmix.cli; raise SystemExit(svmix.cli.main(['train', '--algo', 'nosuch']))")
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "invalid choice: 'nosuch'" in err[0] and "'svmix'" in err[0]


def test_an_unknown_algo_is_looked_up_in_the_registry():
    """A mixer added to svmix/nn/mixers.py is no built-in name, yet a valid --algo in a fresh
    process: a name the static list lacks loads the registry and asks it."""
    r = _python("import sys\n"
                "from svmix.commands.names import AlgoChoices\n"
                "c = AlgoChoices()\n"
                "known = 'qmix' in c\n"
                "before = 'svmix.nn.mixers' in sys.modules\n"
                "unknown = 'nosuch' in c\n"
                "print(known, before, unknown, 'svmix.nn.mixers' in sys.modules)")
    assert r.stdout.split() == ["True", "False", "False", "True"], r.stderr


def test_static_names_are_the_registrys():
    """names.py spells out what the parser shows; they must be what the learners accept."""
    r = _python("import dataclasses, json\n"
                "from svmix.algos.registry import algo_names, LearnerConfig\n"
                "from svmix.algos.presets import PRESETS\n"
                "print(json.dumps({'algos': algo_names(), 'presets': PRESETS,\n"
                "                  'defaults': dataclasses.asdict(LearnerConfig())}))")
    assert r.returncode == 0, r.stderr
    real = json.loads(r.stdout)
    assert list(names.BUILTIN_ALGOS) == real["algos"]
    assert list(names.PRESET_NAMES) == real["presets"]
    # the learner flags: one per field, named as the field, showing the learner's default
    from svmix.cli import build_parser
    train = next(a for a in build_parser()._subparsers._group_actions[0].choices.items()
                 if a[0] == "train")[1]
    learner = {a.dest: a for g in train._action_groups if g.title.startswith("learner")
               for a in g._group_actions}
    assert learner, "no learner flags"
    for dest, action in learner.items():
        assert dest in real["defaults"], dest
        assert "--" + dest.replace("_", "-") in action.option_strings, dest
        shown = action.help.rsplit("paper preset: ", 1)[1].rstrip(")")
        want = real["defaults"][dest]
        assert shown == (("on" if want else "off") if isinstance(want, bool) else str(want)), dest


def test_algo_choices_see_a_late_registered_mixer():
    from svmix.nn.mixers import MIXERS, VMIXMixer, register_mixer
    choices = names.AlgoChoices()
    assert "svmix" in choices and "idm" in choices and "nosuch" not in choices
    register_mixer("_late_mixer")(VMIXMixer)
    try:
        assert "_late_mixer" in choices and "_late_mixer" in list(choices)
    finally:
        del MIXERS["_late_mixer"]
    assert "_late_mixer" not in choices


_TRAIN_ONE_STEP = r"""
import json, sys
from svmix.cli import main
runs = sys.argv[1]
code = main(["train", "--algo", sys.argv[2], "--episodes", "1", "--horizon", "16",
             "--batch", "8", "--epochs", "1", "--test-episodes", "1", "--runs-dir", runs,
             "--no-progress", "--no-tensorboard", "--json"])
print(json.dumps({"code": code, "dynamo": sorted(m for m in sys.modules
                                                 if m.startswith("torch._dynamo"))}))
"""


@pytest.mark.parametrize("algo", ["svmix", "ippo"])  # the two optimiser owners (vd_ppo, ippo)
def test_training_does_not_import_dynamo(tmp_path, algo):
    r = _python(_TRAIN_ONE_STEP, str(tmp_path), algo)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["code"] == 0
    with open(tmp_path / "figureeight1-v2" / algo / "seed0" / "train.csv") as f:
        rows = list(csv.DictReader(f))
    assert int(rows[-1]["updates"]) >= 1  # the optimisers did step
    assert out["dynamo"] == []
