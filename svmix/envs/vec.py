"""Batched environment: B copies of a scenario stepping together (the training API)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..scenarios.base import Scenario, spec_of

from ..registry import get_scenario
from ..backends import make_kernel
from . import mdp
from .fast_paths import fast_path
from .fast_step import all_finite


class VecEnv:
    """B environments of one scenario, stepped together.

    reset(seed) -> obs (B, N, d), state (B, S), mask (B, N)
    step(actions (B, N)) -> obs, state, reward (B,), terminated (B,), truncated (B,), info

    `terminated` is a collision (reward 0 for that step), `truncated` the horizon L. With
    `auto_reset=True`, finished environments restart at once: the returned obs/state/mask are
    the new episode's first, and the last ones of the finished episode are in
    info["final_obs"], info["final_state"], info["final_mask"] (for bootstrapping).
    info["episode_utility"] holds U = (1/L) sum_t r_t of each finished episode (NaN where the
    env did not finish this step), with info["episode_length"] and
    info["episode_mean_speed"].

    Spaces (Gymnasium `Box`es): `observation_space` (B, N, d), `state_space` (B, S) and
    `action_space` (B, N), with the one-env versions `single_observation_space` (N, d),
    `single_state_space` (S,) and `single_action_space` (N,).

    Actions are accelerations in m/s^2, shaped (B, N) or (B, N, 1): entry [b, i] is the
    command of agent slot i in env b. Any other shape, and NaN or infinite values, raise a
    ValueError. Finite values outside [rl_accel_min_mps2, rl_accel_max_mps2] are clipped to
    that range, silently: it is the action space's bound, and Gaussian policies sample past
    it all the time (SB3 and Flow clip the same way). Entries of empty agent slots (Merge)
    are ignored. `None` drives every RL vehicle as a human (the IDM baseline).
    """

    def __init__(self, scenario: Scenario | str, num_envs: int = 1, backend: str = "native",
                 seed: int | None = None, auto_reset: bool = True, **overrides: Any):
        self.scenario = get_scenario(scenario, **overrides)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) \
                or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.num_envs = int(num_envs)
        self.backend = backend
        self.auto_reset = auto_reset
        self.kernel = make_kernel(self.scenario, self.num_envs, seed, backend)
        self.num_agents = self.scenario.num_agents
        self.obs_dim = mdp.obs_dim(self.scenario)
        self.state_dim = mdp.state_dim(self.scenario)
        self.horizon = self.scenario.horizon_steps
        B = self.num_envs
        self._t = np.zeros(B, np.int64)
        self._acc = np.zeros((2, B))  # per env: return and speed sum of the episode so far
        self._ret, self._speed_sum = self._acc
        self._needs_reset = True
        self._fast = fast_path(self.kernel) if backend == "native" else None
        # one compiled call per step (kernel step, MDP outputs, bookkeeping) where it exists
        self._fused = self._fast if getattr(self._fast, "fused", False) else None
        self._want = (B, self.num_agents)
        self._want1 = self._want + (1,)
        # constants of every step's info (read-only, so that sharing them is safe)
        self._nan = np.full(B, np.nan)
        self._zeros = np.zeros(B, np.int64)
        for a in (self._nan, self._zeros):
            a.setflags(write=False)
        self._num_vehicles = None
        if backend == "native" and spec_of(self.scenario).closed:  # all slots full
            self._num_vehicles = np.full(B, self.kernel.num_slots)
            self._num_vehicles.setflags(write=False)
        self._build_spaces()

    def _build_spaces(self) -> None:
        from gymnasium import spaces
        sc, B, N = self.scenario, self.num_envs, self.num_agents
        lo, hi = sc.rl_accel_min_mps2, sc.rl_accel_max_mps2
        self.single_observation_space = spaces.Box(-1.0, 1.0, (N, self.obs_dim), np.float32)
        self.single_state_space = spaces.Box(-1.0, 1.0, (self.state_dim,), np.float32)
        self.single_action_space = spaces.Box(lo, hi, (N,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (B, N, self.obs_dim), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (B, self.state_dim), np.float32)
        self.action_space = spaces.Box(lo, hi, (B, N), np.float32)

    # -- API ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, envs: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start new episodes: in every env, or only where the (B,) bool mask `envs` is True
        (the others carry on). `seed` reseeds the random stream first. Returns obs, state,
        mask of all B envs."""
        if seed is not None:
            self.kernel.seed(seed)
        if envs is None:
            self.kernel.reset()
            self._t[:] = 0
            self._ret[:] = 0.0
            self._speed_sum[:] = 0.0
            self._needs_reset = False
        else:
            envs = np.asarray(envs, dtype=bool)
            if envs.shape != (self.num_envs,):
                raise ValueError(f"envs has shape {envs.shape}: expected a (num_envs,) = "
                                 f"({self.num_envs},) bool mask")
            if self._needs_reset and not envs.all():
                raise RuntimeError("call reset() of every env first")
            self.kernel.reset(envs)
            self._t[envs] = 0
            self._ret[envs] = 0.0
            self._speed_sum[envs] = 0.0
            self._needs_reset = False
        return self._observe()

    @property
    def needs_reset(self) -> bool:
        """True before the first reset() and, without auto_reset, once every env has ended."""
        return self._needs_reset

    def step(self, actions: np.ndarray):
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = self._check_actions(actions)
        if self._fused is not None:
            return self._step_fused(a)
        k = self.kernel
        ev = k.step(a)
        t = self._t
        t += 1
        fast = self._fast
        if fast is not None and hasattr(fast, "outputs"):
            obs, state, mask, terms, mean_speed, agent_g, v2v_g = fast.outputs(
                k, ev.collided, ev.waiting)
        else:
            if fast is not None:
                terms, mean_speed = fast.rewards(k, ev.collided, ev.waiting)
            else:
                terms, mean_speed = mdp.reward_terms(k, ev.collided, ev.waiting), \
                    self._mean_speed()
            obs, state, mask = self._observe()
            if fast is not None:
                agent_g, v2v_g = fast.graphs(k, mask)
            else:
                agent_g, v2v_g = mdp.agent_graph(mask), mdp.v2v_graph(k, mask)
        reward = terms["reward"]
        terminated = ev.collided
        truncated = t >= self.horizon
        truncated &= ~terminated
        self._ret += reward
        self._speed_sum += mean_speed
        done = terminated | truncated
        info: dict[str, Any] = {
            "reward_terms": {"speed": terms["speed"],
                             "headway_penalty": terms["headway_penalty"]},
            "mean_speed": mean_speed,
            "num_vehicles": self._num_vehicles if self._num_vehicles is not None
            else k.alive.sum(axis=1),
            "collided": ev.collided, "rear_end": ev.rear_end, "conflict": ev.conflict,
            "inserted": ev.inserted, "exited": ev.exited, "waiting": ev.waiting,
            "agent_graph": agent_g,
            "v2v_graph": v2v_g,
            "t": t.copy(),
        }
        obs, state = self._end_episodes(done.any(), terminated, truncated, obs, state, mask,
                                        info)
        return obs, state, reward, terminated.copy(), truncated, info

    def _step_fused(self, a):
        """step() through the fast path's single compiled call: the same outputs."""
        obs, state, reward, terminated, truncated, info, mask, n_done = \
            self._fused.step(self.kernel, a, self._t, self._acc, self.horizon)
        info["t"] = self._t.copy()
        obs, state = self._end_episodes(n_done, terminated, truncated, obs, state, mask, info)
        return obs, state, reward, terminated, truncated, info

    def _end_episodes(self, any_done, terminated, truncated, obs, state, mask, info):
        """The episode entries of info; with auto-reset, restart the finished envs (their
        last obs/state/mask go to info). Returns the obs and state to hand out."""
        if not any_done:  # nobody finished: the common case, without three np.where calls
            info["episode_utility"] = info["episode_mean_speed"] = self._nan
            info["episode_length"] = self._zeros
            return obs, state
        t = self._t
        done = terminated | truncated
        info["episode_utility"] = np.where(done, self._ret / self.horizon, np.nan)
        info["episode_length"] = np.where(done, t, 0)
        info["episode_mean_speed"] = np.where(done, self._speed_sum / np.maximum(t, 1),
                                              np.nan)
        if self.auto_reset:
            info["final_obs"], info["final_state"], info["final_mask"] = obs, state, mask
            self.kernel.reset(done)
            t[done] = 0
            self._ret[done] = 0.0
            self._speed_sum[done] = 0.0
            obs, state, _ = self._observe()
        elif done.all():
            self._needs_reset = True
        return obs, state

    def close(self) -> None:
        self.kernel.close()

    # -- helpers --------------------------------------------------------------------------
    def _observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.kernel
        if self._fast is not None:
            return self._fast.observe(k)
        feats = mdp.vehicle_features(k) if self.scenario.obs_mode == "paper" or \
            self.state_dim == 3 * k.num_slots else None
        obs = mdp.observations(k, feats)
        return obs, mdp.global_state(k, obs, feats), k.agent_vehicle >= 0

    def _mean_speed(self) -> np.ndarray:
        k = self.kernel
        n = k.alive.sum(axis=1)
        return np.where(n > 0, np.sum(np.where(k.alive, k.v, 0.0), axis=1) / np.maximum(n, 1),
                        0.0)

    def _check_actions(self, actions) -> np.ndarray | None:
        if actions is None:  # every vehicle drives as a human (the IDM baseline)
            return None
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions of type {type(actions).__name__} are not a numeric "
                             "array of accelerations in m/s^2") from None
        want = self._want
        if a.shape == self._want1:
            a = a[..., 0]
        if a.shape != want:
            raise ValueError(f"actions have shape {a.shape}: expected (num_envs, num_agents) "
                             f"= {want} or {want + (1,)}, accelerations in m/s^2")
        if not all_finite(a):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"actions contain NaN or infinite values (first at env {bad[0]}, "
                             f"agent {bad[1]})")
        return a


def make_vec_env(scenario: Scenario | str, num_envs: int = 1, backend: str = "native",
                 seed: int | None = None, **overrides: Any) -> VecEnv:
    """A batched env for a preset name ("figureeight1", "merge1", ...) or a scenario object;
    `overrides` replace scenario fields (e.g. horizon_steps=500)."""
    return VecEnv(scenario, num_envs=num_envs, backend=backend, seed=seed, **overrides)
