"""PettingZoo ParallelEnv adapter over a single-environment VecEnv (the ecosystem API).

Slot semantics (the paper's fixed-N formulation):

* All N agent slots are agents ("agent_0" ... "agent_{N-1}"), present from reset to the end of
  the episode; `agents` never shrinks mid-episode, so SuperSuit's `black_death` wrapper is not
  needed (and SuperSuit 3.11's is broken after one episode anyway).
* In Merge an agent slot can be empty (fewer RL vehicles than N in the network): it observes
  zeros, its action is ignored and `infos[agent]["active"]` is False. Slots fill in FIFO order
  of the RL vehicles' arrival, so agent i is not the same vehicle for the whole episode.
* Every agent, active or not, receives the team reward r_t (eq. (2)).
* An active agent missing from the action dict drives at 0 m/s^2 for that step; actions
  outside the action space are clipped to it. Each is reported by one warning per env.

Infos are flat dicts of scalars with the same keys at reset and at every step (INFO_KEYS).
`episode_utility` (U = (1/L) sum_t r_t), `episode_mean_speed` and `episode_length` describe the
episode that ends at this step; they are 0 on every other step (`episode_length > 0` marks the
end; 0 rather than NaN, because NaN != NaN fails PettingZoo's and Gymnasium's equality checks).
`last_episode_utility`, `last_episode_mean_speed` and `last_episode_length` hold the same
figures of the env's latest finished episode and keep them through reset(): wrappers that
merge the reset's infos over the final step's (SuperSuit's vector env does) keep them there.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..scenarios import Scenario
from .vec import VecEnv

RENDER_MODES = ("rgb_array",)
#: Keys of every agent's info dict, at reset and at every step.
INFO_KEYS = ("active", "t", "mean_speed", "num_vehicles", "reward_speed",
             "reward_headway_penalty", "collided", "episode_utility", "episode_mean_speed",
             "episode_length", "last_episode_utility", "last_episode_mean_speed",
             "last_episode_length")


class SvmixParallelEnv(ParallelEnv):
    metadata = {"name": "svmix_v0", "render_modes": list(RENDER_MODES), "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, scenario: Scenario | str, backend: str = "native",
                 render_mode: str | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r} is not supported: must be None or "
                             f"one of {list(RENDER_MODES)}")
        self._vec = VecEnv(scenario, num_envs=1, backend=backend, auto_reset=False, **overrides)
        self.scenario = self._vec.scenario
        self.render_mode = render_mode
        # An instance copy: the frame rate follows the scenario's step length.
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.scenario.dt_s)}
        n = self._vec.num_agents
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        sc = self.scenario
        self._lo, self._hi = sc.rl_accel_min_mps2, sc.rl_accel_max_mps2
        self._obs_space = spaces.Box(-1.0, 1.0, (self._vec.obs_dim,), np.float32)
        self._act_space = spaces.Box(self._lo, self._hi, (1,), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (self._vec.state_dim,), np.float32)
        self._state = np.zeros(self._vec.state_dim, np.float32)
        self._mask = np.zeros(n, bool)
        self._info: dict[str, Any] = {}
        self._renderer = None
        self._closed = False
        self._warned: set[str] = set()
        self._last = {"last_episode_utility": 0.0, "last_episode_mean_speed": 0.0,
                      "last_episode_length": 0}

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._check_open()
        obs, state, mask = self._vec.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._state, self._mask = state[0], mask[0]
        k = self._vec.kernel
        alive = k.alive[0]
        n = int(alive.sum())
        speed = float(np.sum(np.where(alive, k.v[0], 0.0)) / max(n, 1))
        self._info = {"t": 0, "mean_speed": speed, "num_vehicles": n, "reward_speed": 0.0, "reward_headway_penalty": 0.0,
                      "collided": False, **_NO_EPISODE_END, **self._last}
        return self._per_agent(obs)

    def step(self, actions: dict[str, Any]):
        self._check_open()
        if not self.agents:
            raise RuntimeError("episode is over: call reset()")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for unknown agents {sorted(unknown)}: "
                             f"agents are {self.agents}")
        a = np.zeros((1, len(self.possible_agents)))
        missing = []
        for i, name in enumerate(self.possible_agents):
            if name in actions:
                try:
                    val = np.asarray(actions[name], dtype=np.float64).reshape(-1)
                except (TypeError, ValueError):
                    raise ValueError(f"action of {name} is not a number: expected one "
                                     "acceleration in m/s^2") from None
                if val.size != 1:
                    raise ValueError(f"action of {name} has {val.size} values: expected one "
                                     "acceleration")
                a[0, i] = val[0]
            elif self._mask[i]:
                missing.append(name)
        if missing:
            self._warn_once("missing", f"no action for active agents {missing}: they drive at "
                            "0 m/s^2 this step (warned once per env)")
        finite = a[np.isfinite(a)]
        if finite.size and (finite.min() < self._lo or finite.max() > self._hi):
            self._warn_once("clipped", f"actions outside the action space [{self._lo}, "
                            f"{self._hi}] m/s^2 are clipped to it (warned once per env)")
        obs, state, reward, term, trunc, info = self._vec.step(a)
        self._state, self._mask = state[0], self._vec.kernel.agent_vehicle[0] >= 0
        self._info = {"t": int(info["t"][0]), "mean_speed": float(info["mean_speed"][0]),
                      "num_vehicles": int(info["num_vehicles"][0]),
                      "reward_speed": float(info["reward_terms"]["speed"][0]),
                      "reward_headway_penalty":
                          float(info["reward_terms"]["headway_penalty"][0]),
                      "collided": bool(info["collided"][0]), **_NO_EPISODE_END}
        if info["episode_length"][0] > 0:
            self._info.update(episode_utility=float(info["episode_utility"][0]),
                              episode_mean_speed=float(info["episode_mean_speed"][0]),
                              episode_length=int(info["episode_length"][0]))
            self._last = {"last_" + n: self._info[n] for n in _NO_EPISODE_END}
        self._info.update(self._last)
        observations, infos = self._per_agent(obs)
        r = float(reward[0])
        done_t, done_tr = bool(term[0]), bool(trunc[0])
        rewards = {ag: r for ag in self.agents}
        terminations = {ag: done_t for ag in self.agents}
        truncations = {ag: done_tr for ag in self.agents}
        if done_t or done_tr:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        return self._state.copy()

    def render(self) -> np.ndarray | None:
        """The current frame as (H, W, 3) uint8 RGB (render_mode "rgb_array"), drawn as in
        `svmix render`; None, with a warning, when the env was made without a render_mode."""
        self._check_open()
        if self.render_mode is None:
            warnings.warn("render() was called on an env made without render_mode: pass "
                          "render_mode='rgb_array' to get frames", stacklevel=2)
            return None
        k = self._vec.kernel
        if self._renderer is None:
            from ..render import Renderer
            self._renderer = Renderer(k)
        info = self._info
        return self._renderer.frame(k, float(k.time_s[0]), float(info.get("mean_speed", 0.0)),
                                    int(info.get("t", 0)))

    def close(self) -> None:
        """Release the simulator and the renderer; the env can no longer be used (closing
        twice is fine)."""
        if self._closed:
            return
        self._closed = True
        self.agents = []
        self._renderer = None
        self._vec.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # -- helpers --------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed: make a new one")

    def _warn_once(self, kind: str, msg: str) -> None:
        if kind not in self._warned:
            self._warned.add(kind)
            warnings.warn(msg, UserWarning, stacklevel=3)

    def _per_agent(self, obs):
        observations = {ag: obs[0, i] for i, ag in enumerate(self.possible_agents)}
        shared = self._info
        infos = {ag: {"active": bool(self._mask[i]), **shared}
                 for i, ag in enumerate(self.possible_agents)}
        return observations, infos


_NO_EPISODE_END = {"episode_utility": 0.0, "episode_mean_speed": 0.0, "episode_length": 0}


def parallel_env(scenario: Scenario | str, backend: str = "native",
                 render_mode: str | None = None, **overrides: Any) -> SvmixParallelEnv:
    """A PettingZoo ParallelEnv for a preset name or scenario object (see the module doc for
    the agent slots, infos and warnings)."""
    return SvmixParallelEnv(scenario, backend=backend, render_mode=render_mode, **overrides)
