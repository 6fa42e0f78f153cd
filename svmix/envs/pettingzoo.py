"""PettingZoo ParallelEnv adapter over a single-environment VecEnv (the ecosystem API).

All N agent slots are agents ("agent_0" ...), present for the whole episode as in the paper's
fixed-N formulation; an empty slot (Merge, fewer RL vehicles than N) observes zeros, its
action is ignored, and infos[agent]["active"] is False.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..scenarios import Scenario
from .vec import VecEnv


class SvmixParallelEnv(ParallelEnv):
    metadata = {"name": "svmix_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, scenario: Scenario | str, backend: str = "native", **overrides: Any):
        self._vec = VecEnv(scenario, num_envs=1, backend=backend, auto_reset=False, **overrides)
        self.scenario = self._vec.scenario
        n = self._vec.num_agents
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        sc = self.scenario
        self._obs_space = spaces.Box(-1.0, 1.0, (self._vec.obs_dim,), np.float32)
        self._act_space = spaces.Box(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2, (1,),
                                     np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (self._vec.state_dim,), np.float32)
        self._state = np.zeros(self._vec.state_dim, np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, state, mask = self._vec.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._state = state[0]
        return self._per_agent(obs, mask, {})

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("episode is over: call reset()")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for unknown agents {sorted(unknown)}: "
                             f"agents are {self.agents}")
        a = np.zeros((1, len(self.possible_agents)))
        for i, name in enumerate(self.possible_agents):
            if name in actions:
                val = np.asarray(actions[name], dtype=np.float64).reshape(-1)
                if val.size != 1:
                    raise ValueError(f"action of {name} has {val.size} values: expected one "
                                     "acceleration")
                a[0, i] = val[0]
        obs, state, reward, term, trunc, info = self._vec.step(a)
        self._state = state[0]
        observations, infos = self._per_agent(obs, obs is not None and self._mask(), info)
        rewards = {ag: float(reward[0]) for ag in self.agents}
        terminations = {ag: bool(term[0]) for ag in self.agents}
        truncations = {ag: bool(trunc[0]) for ag in self.agents}
        if term[0] or trunc[0]:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        return self._state.copy()

    def close(self) -> None:
        self._vec.close()

    def _mask(self) -> np.ndarray:
        return self._vec.kernel.agent_vehicle >= 0

    def _per_agent(self, obs, mask, info):
        mask = np.asarray(mask)
        observations = {ag: obs[0, i] for i, ag in enumerate(self.possible_agents)}
        shared = {}
        if info:
            shared = {"reward_terms": {n: float(t[0]) for n, t in info["reward_terms"].items()},
                      "mean_speed": float(info["mean_speed"][0]),
                      "collided": bool(info["collided"][0])}
        infos = {ag: {"active": bool(mask[0, i]), **shared}
                 for i, ag in enumerate(self.possible_agents)}
        return observations, infos


def parallel_env(scenario: Scenario | str, backend: str = "native",
                 **overrides: Any) -> SvmixParallelEnv:
    """A PettingZoo ParallelEnv for a preset name or scenario object."""
    return SvmixParallelEnv(scenario, backend=backend, **overrides)
