"""The package's import graph has no cycle and no import from a lower layer to a higher one:
every `import` and `from ... import` in svmix, at module level and inside functions alike (a
lazy import still makes the two modules depend on each other), plus importlib.import_module
calls with a literal name."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "svmix"

#: The layers, bottom first, listed once. A module may import its own layer and the layers
#: below it, never one above. Each entry names a module or a package under svmix ("" is the
#: package root, the public API that re-exports from below); the longest match places a module.
LAYERS: list[tuple[str, ...]] = [
    ("version", "paper", "scenarios.base"),
    ("sim",),
    ("sumo",),
    ("envs.mdp", "envs.fast_step"),
    ("scenarios",),
    ("backends", "registry"),
    ("render",),
    ("envs",),
    ("nn",),
    ("algos",),
    ("adapters",),
    ("experiments",),
    ("experiments.sweep",),
    ("experiments.report",),
    ("bench",),
    ("commands",),
    ("cli",),
    ("", "__main__"),
]


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PKG.rglob("*.py")}


def _resolve(mod: str, is_pkg: bool, level: int, name: str | None) -> str:
    """The absolute name of a (possibly relative) import inside module ``mod``."""
    if level == 0:
        return name or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node.level, node.module)
                # `from pkg import sub` imports the submodule pkg.sub if there is one
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [base, *subs]
            elif (isinstance(node, ast.Call) and getattr(node.func, "attr", None) ==
                  "import_module" and node.args):
                arg = node.args[0]
                if isinstance(arg, ast.Constant):
                    targets = [arg.value]
                elif isinstance(arg, ast.JoinedStr) and isinstance(arg.values[0], ast.Constant):
                    # f"svmix.commands.{name}": any module under that prefix
                    prefix = arg.values[0].value
                    targets = [m for m in mods if m.startswith(prefix)]
            for t in targets:
                # the innermost svmix module named (svmix.a.b.name -> svmix.a.b)
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != mod:
                    graph[mod].add(t)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (c := visit(n)):
                return c
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_the_graph_sees_imports():
    g = import_graph()
    assert "svmix.sim.kernel" in g["svmix.scenarios.figure_eight.kernel"]  # module level
    # inside a function
    assert "svmix.scenarios.figure_eight.kernel" in g["svmix.scenarios.figure_eight.spec"]
    assert "svmix.sumo" in g["svmix.backends"]  # importlib.import_module("svmix.sumo")
    assert "svmix.commands.train" in g["svmix.cli"]  # import_module(f"svmix.commands.{name}")
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)


def layer_of(module: str) -> int | None:
    """The index in LAYERS of a module (svmix.a.b), by the longest listed prefix."""
    rel = module.removeprefix("svmix").removeprefix(".")
    best, best_len = None, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            if (name == "" and rel == "") or rel == name or (name and rel.startswith(name + ".")):
                if len(name) > best_len:
                    best, best_len = i, len(name)
    return best


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """'a -> b' for every import from a lower layer to a higher one."""
    return [f"{a} (layer {layer_of(a)}) -> {b} (layer {layer_of(b)})"
            for a in sorted(graph) for b in sorted(graph[a])
            if layer_of(a) is not None and layer_of(b) is not None and layer_of(b) > layer_of(a)]


def test_the_layers_place_modules_and_see_an_upward_import():
    assert layer_of("svmix") == len(LAYERS) - 1
    assert layer_of("svmix.experiments.report.claims") > layer_of("svmix.experiments.protocol")
    assert layer_of("svmix.sim.kernel") < layer_of("svmix.sumo.kernel")
    graph = {"svmix.sim.kernel": {"svmix.envs.vec"}, "svmix.envs.vec": {"svmix.sim.kernel"}}
    assert upward_imports(graph) == ["svmix.sim.kernel (layer 1) -> svmix.envs.vec (layer 7)"]


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in import_graph() if layer_of(m) is None)
    assert not unplaced, f"modules in no layer (add them to LAYERS): {unplaced}"


def test_no_import_from_a_lower_layer_to_a_higher_one():
    bad = upward_imports(import_graph())
    assert not bad, "imports that run up the layers:\n" + "\n".join(bad)


def _scenario_type_checks(root: Path) -> list[str]:
    """'file:line' of every isinstance / type(...) is check naming a scenario family class
    (a Scenario subclass, or a family's kernel class) outside svmix/scenarios/."""
    import inspect

    import svmix.scenarios as scenarios
    names = {n for n, obj in vars(scenarios).items()
             if inspect.isclass(obj) and issubclass(obj, scenarios.Scenario)
             and obj is not scenarios.Scenario}
    names |= {"FigureEightKernel", "MergeKernel"}
    found = []
    for path in sorted(root.rglob("*.py")):
        if (root / "scenarios") in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            named = set()
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance" \
                    and len(node.args) == 2:
                named = {n.id if isinstance(n, ast.Name) else getattr(n, "attr", None)
                         for n in ast.walk(node.args[1])}
            elif isinstance(node, ast.Compare) and any(isinstance(o, (ast.Is, ast.IsNot))
                                                       for o in node.ops):
                named = {n.id if isinstance(n, ast.Name) else getattr(n, "attr", None)
                         for c in node.comparators for n in ast.walk(c)}
            if named & names:
                found.append(f"{path.relative_to(root.parent)}:{node.lineno}")
    return found


def test_the_scenario_check_finds_a_type_check(tmp_path):
    pkg = tmp_path / "svmix"
    (pkg / "scenarios").mkdir(parents=True)
    (pkg / "envs.py").write_text("def f(sc):\n    return isinstance(sc, FigureEight)\n")
    (pkg / "scenarios" / "x.py").write_text("def f(sc):\n    return isinstance(sc, Merge)\n")
    (pkg / "sim.py").write_text("def g(k):\n    return type(k) is MergeKernel\n")
    assert _scenario_type_checks(pkg) == ["svmix/envs.py:2", "svmix/sim.py:2"]


def test_nothing_outside_the_scenario_packages_asks_which_scenario_it_holds():
    found = _scenario_type_checks(PKG)
    assert not found, f"scenario type checks outside svmix/scenarios/ (ask the ScenarioSpec): {found}"
