"""Fast path of the MDP for the native merge kernel (see svmix.envs.mdp): compiled gathers
and sums over the kernel's env-major arrays (svmix.scenarios.merge.mdp_jit), with the values of the
generic functions (bit for bit, except the summation order of the reward's sums)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ...sim import formulas
from . import kernel_jit as merge_jit, mdp_jit as merge_mdp, kernel_params as merge_params
from .kernel_jit import ALIVE, step_envs
from ...envs import fast_step, mdp
from ...envs.fast_step import cache_depends_on, count_episode_ends
from ...envs.mdp import _EPS32


@njit(cache=True, error_model="numpy")
def _step(F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, cmd, has_cmd, noise, has_noise,
          evb, evi, vmax, half, r2, vd, coef, desired_gap, t_min, flow, eps, cw, obs, mask, g,
          close, out, t, acc, horizon):
    """One VecEnv step in one call: the kernel step (MergeKernel.step), the MDP outputs
    (merge_mdp.outputs) and the episode bookkeeping (fast_step). evb rows: rear-end,
    conflict, collided, terminated, truncated; evi rows: inserted, exited, waiting, vehicles
    present. Returns the number of envs whose episode ended."""
    B = F.shape[0]
    M = F.shape[2] - 1
    step_envs(0, B, F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, cmd, has_cmd, noise,
              has_noise, evb, evi)
    for b in range(B):
        evb[3, b] = evb[2, b]
        n = 0
        for m in range(M):
            n += Z[b, ALIVE, m]
        evi[3, b] = n
    merge_mdp.outputs(F, I, Z, XY, P, AV, vmax, half, r2, vd, coef, desired_gap, t_min, flow,
                      eps, cw, evi[2], evb[2], obs, mask, g, close, out)
    return count_episode_ends(t, acc, horizon, out[:, 0], out[:, 3], evb[3], evb[4])


cache_depends_on(_step, merge_jit, formulas, merge_params, merge_mdp, fast_step)


class MergeFast:
    """Merge, paper observations. `observe` also builds both graphs (they need the same
    agent positions); `graphs` hands them out for the mask `observe` returned last.
    Every call returns fresh arrays: callers (rollout buffers) keep earlier ones."""

    def __init__(self, k):
        sc = k.scenario
        self._mask = self._g = self._close = None
        self.fused = not k._split  # large batches split the kernel step over threads
        self._obs_consts = (float(sc.speed_limit_mps), float(k.half_extent),
                            float(sc.comm_range_m) ** 2)
        self._rew_consts = (float(sc.desired_speed_mps), float(sc.penalty_coef),
                            float(sc.desired_gap_m), float(sc.headway_time_s),
                            sc.reward == "flow", _EPS32, bool(sc.reward_counts_waiting))

    def _buffers(self, k):
        B, N = k.num_envs, k.num_agents
        return (np.empty((B, N, 9), np.float32), np.empty((B, N), bool),
                np.empty((B, N, N), bool), np.empty((B, N, N), bool))

    def observe(self, k):
        obs, mask, g, close = self._buffers(k)
        merge_mdp.observe(k._F, k._I, k._xy, k.agent_vehicle, *self._obs_consts,
                          obs, mask, g, close)
        self._mask, self._g, self._close = mask, g, close
        return obs, obs.reshape(k.num_envs, -1), mask

    def rewards(self, k, collided, waiting=None):
        out = np.empty((k.num_envs, 4))
        merge_mdp.rewards(k._F, k._I, k._Z, k._xy, k._P, k.agent_vehicle, *self._rew_consts,
                          self._waiting(k, waiting), np.ascontiguousarray(collided, bool), out)
        return {"reward": out[:, 0], "speed": out[:, 1], "headway_penalty": out[:, 2]}, out[:, 3]

    def _waiting(self, k, waiting):
        """The (B,) int64 waiting counts the speed term needs (reward_counts_waiting)."""
        if waiting is None:
            if self._rew_consts[-1]:
                raise ValueError("reward_counts_waiting needs the waiting counts")
            return np.zeros(k.num_envs, np.int64)
        return np.ascontiguousarray(waiting, np.int64)

    def outputs(self, k, collided, waiting=None):
        """(obs, state, mask, reward terms, mean speed, agent graph, V2V graph) in one call."""
        obs, mask, g, close = self._buffers(k)
        out = np.empty((k.num_envs, 4))
        merge_mdp.outputs(k._F, k._I, k._Z, k._xy, k._P, k.agent_vehicle, *self._obs_consts,
                          *self._rew_consts, self._waiting(k, waiting),
                          np.ascontiguousarray(collided, bool),
                          obs, mask, g, close, out)
        self._mask, self._g, self._close = mask, g, close
        terms = {"reward": out[:, 0], "speed": out[:, 1], "headway_penalty": out[:, 2]}
        return obs, obs.reshape(k.num_envs, -1), mask, terms, out[:, 3], g, close

    def step(self, k, cmd, t, acc, horizon):
        """The kernel step and every MDP output of a VecEnv step, in one compiled call
        (small batches; see VecEnv.step), drawing the kernel's noise as its step does.
        Returns (obs, state, reward, terminated, truncated, info, mask, number of episodes
        ended): fresh arrays (rows of a few), info as VecEnv.step's without "t" and the
        episode entries."""
        B, N = k.num_envs, k.num_agents
        sc = k.scenario
        has_cmd = cmd is not None
        cmd = np.ascontiguousarray(cmd) if has_cmd else k._no_cmd  # (B, N) float64, checked
        has_noise = sc.human_noise_std > 0
        noise = k.rng.standard_normal((sc.sim_substeps, B, k.num_slots)) if has_noise \
            else k._no_noise
        obs, mask, g, close = self._buffers(k)
        out = np.empty((B, 4))
        evb = np.empty((5, B), bool)
        evi = np.empty((4, B), np.int64)
        n_done = _step(*k._state(), cmd, has_cmd, noise, has_noise, evb, evi,
                       *self._obs_consts, *self._rew_consts, obs, mask, g, close, out, t, acc,
                       horizon)
        self._mask, self._g, self._close = mask, g, close
        info = {"reward_terms": {"speed": out[:, 1], "headway_penalty": out[:, 2]},
                "mean_speed": out[:, 3], "num_vehicles": evi[3], "collided": evb[2],
                "rear_end": evb[0], "conflict": evb[1], "inserted": evi[0],
                "exited": evi[1], "waiting": evi[2], "agent_graph": g, "v2v_graph": close}
        return obs, obs.reshape(B, -1), out[:, 0], evb[3], evb[4], info, mask, n_done

    def graphs(self, k, mask):
        if mask is not self._mask:  # not the mask `observe` returned: the definition
            return mdp.agent_graph(mask), mdp.v2v_graph(k, mask)
        return self._g, self._close
