"""Throughput of the full MDP: VecEnv.step with zero actions, which runs the dynamics, the
observations, the global state, the reward terms and the graphs — everything a learner pays
for per step, nothing of the learner itself.

Rates are env-steps per second (B x steps / seconds), the median of `repeats` timed runs
after an untimed warm-up. The warm-up also matters for Merge, which starts empty: timing from
t = 0 would measure a road with two vehicles on it instead of a full one.
"""

from __future__ import annotations

import platform
import sys
import time
from typing import Any, Iterable

import numpy as np

DEFAULT_SCENARIOS = ("figureeight1", "merge1")
DEFAULT_BATCHES = (1, 64, 1024)
BACKENDS = ("native", "sumo")


def _backends(backend: str) -> list[str]:
    if backend == "both":
        return list(BACKENDS)
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is unknown: must be native, sumo or both")
    return [backend]


def check_backend(backend: str, scenarios: Iterable[str]) -> None:
    """Fail before any timing if a backend cannot build a kernel (SUMO not installed or not
    implemented), so `--backend both` does not spend minutes on native first."""
    from .registry import get_scenario
    from .backends import make_kernel
    for name in scenarios:
        sc = get_scenario(name)
        try:
            k = make_kernel(sc, 1, 0, backend)
        except (ImportError, RuntimeError, NotImplementedError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"backend {backend!r} is not available (its kernel could not be "
                             f"built: not installed or not implemented yet): {msg}") from None
        k.close()


def bench_one(scenario: str, batch: int, steps: int = 100, repeats: int = 3,
              warmup: int = 50, seed: int = 0, backend: str = "native") -> dict[str, Any]:
    """Time VecEnv.step(zeros) for one scenario and batch size; returns a result row."""
    from .envs.vec import make_vec_env
    env = make_vec_env(scenario, num_envs=batch, seed=seed, backend=backend)
    try:
        env.reset(seed)
        a = np.zeros((batch, env.num_agents))
        for _ in range(warmup):
            env.step(a)
        times = []
        vehicles = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(steps):
                env.step(a)
            times.append(time.perf_counter() - t0)
            vehicles.append(float(env.kernel.alive.sum(axis=1).mean()))
    finally:
        env.close()
    med = float(np.median(times))
    return {
        "scenario": scenario, "backend": backend, "batch": batch, "steps": steps,
        "repeats": repeats, "warmup": warmup,
        "env_steps_per_s": batch * steps / med,
        "ms_per_step": 1e3 * med / steps,
        "vehicles_mean": float(np.mean(vehicles)),
        "times_s": times,
    }


def run_bench(scenarios: Iterable[str] = DEFAULT_SCENARIOS,
              batches: Iterable[int] = DEFAULT_BATCHES, steps: int = 100, repeats: int = 3,
              warmup: int = 50, seed: int = 0, backend: str = "native",
              progress: bool = False) -> dict[str, Any]:
    """Every (backend, scenario, batch) combination; returns {"rows": [...], "machine": ...}."""
    scenarios, batches = list(scenarios), [int(b) for b in batches]
    if not scenarios:
        raise ValueError("scenarios is empty: give at least one preset name")
    if not batches or min(batches) < 1:
        raise ValueError(f"batch sizes {batches} are invalid: each must be an integer >= 1")
    for name, val, lo in (("steps", steps, 1), ("repeats", repeats, 1), ("warmup", warmup, 0)):
        if not isinstance(val, int) or val < lo:
            raise ValueError(f"{name}={val!r} is invalid: must be an integer >= {lo}")
    from .registry import get_scenario
    for name in scenarios:
        get_scenario(name)  # unknown names fail here, before any timing
    backends = _backends(backend)
    for be in backends:
        if be != "native":
            check_backend(be, scenarios)
    rows, ratios = [], []
    # Backends innermost, so that with `both` each pair is measured back to back under the
    # same machine load and the native/SUMO ratio is a fair one.
    for name in scenarios:
        for b in batches:
            pair = {}
            for be in backends:
                if progress:
                    print(f"bench: {be} {name} B={b} ...", file=sys.stderr, flush=True)
                pair[be] = bench_one(name, b, steps, repeats, warmup, seed, be)
                rows.append(pair[be])
            if len(pair) == 2:
                ratios.append({"scenario": name, "batch": b, "native_over_sumo":
                               pair["native"]["env_steps_per_s"]
                               / pair["sumo"]["env_steps_per_s"]})
    import os
    return {"rows": rows, "ratios": ratios, "machine": {
        "python": platform.python_version(), "numpy": np.__version__,
        "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
        "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}}


def format_table(result: dict[str, Any], markdown: bool = False) -> str:
    """Rows as a table: one line per (backend, scenario, batch)."""
    head = ["scenario", "backend", "B", "env-steps/s", "ms/step", "vehicles"]
    lines = []
    for r in result["rows"]:
        lines.append([r["scenario"], r["backend"], str(r["batch"]),
                      f"{r['env_steps_per_s']:,.0f}", f"{r['ms_per_step']:.3f}",
                      f"{r['vehicles_mean']:.1f}"])
    if markdown:
        out = ["| " + " | ".join(head) + " |",
               "|" + "|".join(["---"] * 3 + ["---:"] * 3) + "|"]
        out += ["| " + " | ".join(c) + " |" for c in lines]
    else:
        w = [max(len(h), *(len(c[i]) for c in lines)) for i, h in enumerate(head)]
        fmt = lambda c: "  ".join(  # noqa: E731
            x.ljust(w[i]) if i < 2 else x.rjust(w[i]) for i, x in enumerate(c))
        out = [fmt(head), fmt(["-" * n for n in w])] + [fmt(c) for c in lines]
    for q in result.get("ratios", []):
        out.append(f"native/SUMO {q['scenario']} B={q['batch']}: {q['native_over_sumo']:.2f}x")
    r0 = result["rows"][0] if result["rows"] else {}
    m = result["machine"]
    out.append("")
    out.append(f"VecEnv.step(zeros): median of {r0.get('repeats')} x {r0.get('steps')} steps "
               f"after {r0.get('warmup')} warm-up steps; {m['cpus']} CPUs, Python "
               f"{m['python']}, NumPy {m['numpy']}, {m['when']}")
    return "\n".join(out)
