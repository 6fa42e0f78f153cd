"""svmix: SVMIX and its baselines for multi-agent RL in connected autonomous driving.

Importing svmix does no work: simulators, torch and SUMO load only when used.
"""

from __future__ import annotations

from typing import Any

from .registry import PRESETS, VERSIONS, get_scenario
from .scenarios import FigureEight, IDMParams, Merge, Scenario
from .version import __version__

__all__ = ["FigureEight", "Merge", "IDMParams", "Scenario", "PRESETS", "VERSIONS", "get_scenario",
           "make_vec_env", "parallel_env"]


def make_vec_env(scenario: Scenario | str, num_envs: int = 1, backend: str = "native",
                 seed: int | None = None, **overrides: Any):
    """Batched env (see svmix.envs.vec.VecEnv) for a preset name or a scenario object."""
    from .envs.vec import make_vec_env as _make
    return _make(scenario, num_envs=num_envs, backend=backend, seed=seed, **overrides)


def parallel_env(scenario: Scenario | str, backend: str = "native",
                 render_mode: str | None = None, **overrides: Any):
    """PettingZoo ParallelEnv for a preset name or a scenario object (render_mode None or
    "rgb_array")."""
    from .envs.pettingzoo import parallel_env as _make
    return _make(scenario, backend=backend, render_mode=render_mode, **overrides)
