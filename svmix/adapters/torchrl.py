"""TorchRL adapter: svmix's fast VecEnv as a batched TorchRL `EnvBase` (extra `svmix[torchrl]`).

Batch size (B,): one TorchRL env holds B svmix envs, and the agents are a dimension of one
group, "agents", as in TorchRL's multi-agent envs (VMAS) and BenchMARL:

    ("agents", "observation")  (B, N, d) float32, o_i in [-1, 1]
    ("agents", "mask")         (B, N) bool, the agent slot holds a vehicle (Merge's empty
                               slots observe zeros and their actions are ignored)
    ("agents", "action")       (B, N, 1) float32, acceleration in m/s^2
    ("agents", "reward")       (B, N, 1) float32, the team reward r_t for every agent
    "state"                    (B, S) float32, the global state s_t
    "done", "terminated", "truncated"  (B, 1) bool: terminated is a collision, truncated
                               the horizon
    "episode_utility", "episode_mean_speed"  (B, 1) float32, "episode_length" (B, 1) int64:
                               U, mean speed and length of the episode that ends at this step
                               (0 on every other step)

Partial resets ("_reset", as in rollouts that don't stop at the first done) restart only the
flagged envs. `set_seed(s)` reseeds the simulator's stream (it takes effect from the next
step or reset). Out-of-range actions are clipped, as in the VecEnv.

    from svmix.adapters.torchrl import SvmixTorchRLEnv
    from torchrl.envs.utils import check_env_specs
    env = SvmixTorchRLEnv("merge1", num_envs=8)
    check_env_specs(env)
    td = env.rollout(100)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..envs.vec import VecEnv as SvmixVecEnv
from ..scenarios import Scenario
from ._extras import require

torch = require("torch", "torchrl")
_tensordict = require("tensordict", "torchrl")
_envs = require("torchrl.envs", "torchrl")
_specs = require("torchrl.data", "torchrl")

__all__ = ["SvmixTorchRLEnv", "GROUP"]

GROUP = "agents"  #: the one agent group's key


class SvmixTorchRLEnv(_envs.EnvBase):
    """B svmix envs as one batched TorchRL env (see the module doc for its keys)."""

    def __init__(self, scenario: str | Scenario, num_envs: int = 1, seed: int | None = None,
                 backend: str = "native", device: Any = "cpu", **overrides: Any):
        self.env = SvmixVecEnv(scenario, num_envs=num_envs, backend=backend, seed=seed,
                               auto_reset=False, **overrides)
        e = self.env
        super().__init__(device=device, batch_size=torch.Size([e.num_envs]))
        self.scenario = e.scenario
        self.num_agents = e.num_agents
        self.agent_names = [f"agent_{i}" for i in range(e.num_agents)]
        self._make_specs()

    # -- specs ----------------------------------------------------------------------------
    def _make_specs(self) -> None:
        S = _specs
        e, dev = self.env, self.device
        B, N = e.num_envs, e.num_agents
        sc = e.scenario
        f32 = torch.float32
        self.observation_spec = S.Composite(
            {GROUP: S.Composite(
                {"observation": S.Bounded(-1.0, 1.0, (B, N, e.obs_dim), dtype=f32, device=dev),
                 "mask": S.Categorical(2, (B, N), dtype=torch.bool, device=dev)},
                shape=(B, N), device=dev),
             "state": S.Bounded(-1.0, 1.0, (B, e.state_dim), dtype=f32, device=dev),
             "episode_utility": S.Unbounded((B, 1), dtype=f32, device=dev),
             "episode_mean_speed": S.Unbounded((B, 1), dtype=f32, device=dev),
             "episode_length": S.Unbounded((B, 1), dtype=torch.int64, device=dev)},
            shape=(B,), device=dev)
        self.action_spec = S.Composite(
            {GROUP: S.Composite(
                {"action": S.Bounded(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2, (B, N, 1),
                                     dtype=f32, device=dev)},
                shape=(B, N), device=dev)},
            shape=(B,), device=dev)
        self.reward_spec = S.Composite(
            {GROUP: S.Composite({"reward": S.Unbounded((B, N, 1), dtype=f32, device=dev)},
                                shape=(B, N), device=dev)},
            shape=(B,), device=dev)
        self.done_spec = S.Composite(
            {k: S.Categorical(2, (B, 1), dtype=torch.bool, device=dev)
             for k in ("done", "terminated", "truncated")},
            shape=(B,), device=dev)

    # -- EnvBase --------------------------------------------------------------------------
    def _reset(self, tensordict=None, **kwargs):
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
            if mask.all():
                mask = None
            elif not mask.any():  # nothing to restart: report the current state
                mask = np.zeros(self.env.num_envs, bool)
        if mask is not None and self.env.needs_reset:
            mask = None  # every env had finished: a full reset
        obs, state, agent_mask = self.env.reset(envs=mask)
        B = self.env.num_envs
        zeros = np.zeros((B, 1), bool)
        return self._pack(obs, state, agent_mask, None, zeros, zeros,
                          np.zeros(B), np.zeros(B), np.zeros(B, np.int64))

    def _step(self, tensordict):
        a = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        obs, state, reward, term, trunc, info = self.env.step(a)
        ended = info["episode_length"] > 0
        mask = self.env.kernel.agent_vehicle >= 0
        return self._pack(obs, state, mask, reward, term[:, None], trunc[:, None],
                          np.where(ended, info["episode_utility"], 0.0),
                          np.where(ended, info["episode_mean_speed"], 0.0),
                          info["episode_length"])

    def _set_seed(self, seed: int | None) -> None:
        self.env.kernel.seed(seed)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.env.close()
        try:
            super().close(raise_if_closed=raise_if_closed)
        except TypeError:  # older TorchRL: close() takes no arguments
            super().close()

    # -- helpers --------------------------------------------------------------------------
    def _pack(self, obs, state, mask, reward, term, trunc, utility, speed, length):
        B, N = self.env.num_envs, self.env.num_agents
        dev = self.device
        cpu = dev is None or torch.device(dev).type == "cpu"

        def t(x):  # no copy, except of the VecEnv's read-only arrays
            x = torch.from_numpy(np.require(x, requirements="W"))
            return x if cpu else x.to(dev)
        agents = {"observation": t(obs), "mask": t(mask)}
        if reward is not None:
            agents["reward"] = t(np.repeat(reward.astype(np.float32), N).reshape(B, N, 1))
        # _new_unsafe: the shapes are right by construction, and TensorDict's checks cost
        # ten times the simulator step at small B
        make = _tensordict.TensorDict._new_unsafe
        return make({GROUP: make(agents, batch_size=torch.Size((B, N)), device=dev),
                     "state": t(state), "done": t(term | trunc), "terminated": t(term),
                     "truncated": t(trunc),
                     "episode_utility": t(np.asarray(utility, np.float32)[:, None]),
                     "episode_mean_speed": t(np.asarray(speed, np.float32)[:, None]),
                     "episode_length": t(np.asarray(length, np.int64)[:, None])},
                    batch_size=torch.Size((B,)), device=dev)
