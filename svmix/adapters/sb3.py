"""Stable-Baselines3 adapter: svmix's fast VecEnv as an SB3 VecEnv (extra `svmix[sb3]`).

Each (env, agent slot) pair is one SB3 sub-env, so one SB3 policy acts for every agent:
parameter sharing, as SB3's single-agent algorithms (PPO, A2C, SAC, ...) need. Sub-env
b * N + i is agent slot i of svmix env b; B svmix envs give B * N sub-envs.

* Observations are the agents' o_i (d,), actions one acceleration (1,) in m/s^2, and every
  sub-env of an env receives its team reward r_t.
* An env's N sub-envs end together: `terminated` (a collision) or the horizon, where the info
  says `TimeLimit.truncated = True` so that SB3 bootstraps the value instead of treating the
  horizon as terminal. The finished episode's last observation is in
  `info["terminal_observation"]`, as SB3 expects, next to "episode" ({"r", "l", "t"}, for
  SB3's logger), "episode_utility" (U), "episode_mean_speed" and "collided".
* `seed(s)` takes effect at the next reset(), as in SB3 (so `PPO(..., seed=s)` works).
* Empty agent slots (Merge) are sub-envs too, observing zeros; their actions are ignored.

    from stable_baselines3 import PPO
    from svmix.adapters.sb3 import SB3VecEnv
    env = SB3VecEnv("figureeight1", num_envs=1)
    model = PPO("MlpPolicy", env, seed=0).learn(150_000 * env.num_agents)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from ..envs.vec import VecEnv as SvmixVecEnv
from ..scenarios import Scenario
from ._extras import require

_vec_env = require("stable_baselines3.common.vec_env", "sb3")

__all__ = ["SB3VecEnv", "evaluate_utility"]


class SB3VecEnv(_vec_env.VecEnv):
    """An SB3 VecEnv over B svmix envs x N agent slots (see the module doc).

    `env` is a preset name, a scenario object, or an svmix VecEnv made with auto_reset=True;
    `num_envs` (B), `seed`, `backend` and scenario `overrides` apply to the first two.
    """

    def __init__(self, env: str | Scenario | SvmixVecEnv, num_envs: int = 1,
                 seed: int | None = None, backend: str = "native", **overrides: Any):
        if isinstance(env, SvmixVecEnv):
            if not env.auto_reset:
                raise ValueError("the svmix VecEnv must be made with auto_reset=True: SB3 "
                                 "expects finished sub-envs to restart on their own")
            self.env = env
        else:
            self.env = SvmixVecEnv(env, num_envs=num_envs, backend=backend, seed=seed,
                                   auto_reset=True, **overrides)
        e = self.env
        self.num_agents = e.num_agents
        self.scenario = e.scenario
        obs_space = spaces.Box(-1.0, 1.0, (e.obs_dim,), np.float32)
        sc = e.scenario
        act_space = spaces.Box(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2, (1,), np.float32)
        self.render_mode = None
        super().__init__(e.num_envs * e.num_agents, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._return = np.zeros(e.num_envs)
        self._started = time.time()

    # -- the SB3 VecEnv interface ---------------------------------------------------------
    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        obs, _, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self._return[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.num_envs:
            raise ValueError(f"actions have shape {a.shape}: expected one acceleration per "
                             f"sub-env, ({self.num_envs}, 1)")
        self._actions = a.reshape(self.env.num_envs, self.num_agents)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, _, reward, term, trunc, info = self.env.step(self._actions)
        self._actions = None
        N = self.num_agents
        self._return += reward
        done = term | trunc
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if done.any():
            final_obs = info["final_obs"]
            wall = round(time.time() - self._started, 6)
            for b in np.flatnonzero(done):
                shared = {"TimeLimit.truncated": bool(trunc[b]),
                          "collided": bool(term[b]),
                          "episode_utility": float(info["episode_utility"][b]),
                          "episode_mean_speed": float(info["episode_mean_speed"][b]),
                          "episode": {"r": float(self._return[b]),
                                      "l": int(info["episode_length"][b]), "t": wall}}
                for i in range(N):
                    infos[b * N + i] = {"terminal_observation": final_obs[b, i], **shared}
            self._return[done] = 0.0
        return (obs.reshape(self.num_envs, -1), np.repeat(reward.astype(np.float32), N),
                np.repeat(done, N), infos)

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        target = self if attr_name == "render_mode" else self.env
        return [getattr(target, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"set_attr({attr_name!r}): the sub-envs of an SB3VecEnv share "
                             "one svmix VecEnv, so one of them cannot be changed alone")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(f"env_method({method_name!r}): the sub-envs of an SB3VecEnv "
                             "share one svmix VecEnv; call it on .env")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)


def evaluate_utility(model, scenario: str | Scenario, episodes: int = 5, seed: int = 0,
                     deterministic: bool = True, **overrides: Any) -> list[dict]:
    """Test episodes of an SB3 model on a fresh svmix VecEnv (B = episodes, seeded), all
    agents acting through `model.predict`. One record per episode: utility (U), mean_speed,
    collided, length. `model=None` is the IDM baseline (every vehicle human)."""
    from ..algos.rollout import evaluate

    env = SvmixVecEnv(scenario, num_envs=episodes, seed=seed, **overrides)
    env.kernel.seed(seed)
    B, N, d = episodes, env.num_agents, env.obs_dim

    def act(obs: np.ndarray):
        if model is None:
            return None
        a, _ = model.predict(obs.reshape(B * N, d), deterministic=deterministic)
        return np.asarray(a, np.float64).reshape(B, N)

    try:
        return evaluate(act, env)
    finally:
        env.close()
