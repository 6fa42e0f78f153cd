"""A test skipped for a missing optional dependency names the extra that installs it, and so
does the adapters' own ImportError."""

import ast
import importlib
import sys
from pathlib import Path

import pytest

#: optional module -> the svmix extra that installs it (pyproject.toml)
EXTRA = {"stable_baselines3": "sb3", "supersuit": "sb3", "torchrl": "torchrl",
         "tensordict": "torchrl", "benchmarl": "benchmarl", "libsumo": "sumo", "sumo": "sumo",
         "traci": "sumo", "ray": "ray"}


def _importorskips():
    for path in sorted(Path(__file__).parent.glob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "importorskip" and node.args
                    and isinstance(node.args[0], ast.Constant)):
                reason = next((k.value for k in node.keywords if k.arg == "reason"), None)
                yield path.name, node.lineno, node.args[0].value, reason


def test_every_optional_skip_names_its_extra():
    bad = []
    for name, line, module, reason in _importorskips():
        extra = EXTRA.get(module.split(".")[0])
        if extra is None:
            continue  # a core dependency
        want = f"pip install 'svmix[{extra}]'"
        if not (isinstance(reason, ast.Constant) and want in str(reason.value)):
            bad.append(f"{name}:{line} importorskip({module!r}) lacks {want!r}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("adapter,module,extra", [
    ("sb3", "stable_baselines3", "sb3"),
    ("torchrl", "torchrl", "torchrl"),
    ("benchmarl", "benchmarl", "benchmarl"),
])
def test_adapter_import_error_names_the_extra(monkeypatch, adapter, module, extra):
    for mod in list(sys.modules):
        if mod == module or mod.startswith(module + ".") or mod.startswith("svmix.adapters."):
            monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, module, None)  # importing it now raises ImportError
    with pytest.raises(ImportError, match=rf"pip install 'svmix\[{extra}\]'"):
        importlib.import_module(f"svmix.adapters.{adapter}")
