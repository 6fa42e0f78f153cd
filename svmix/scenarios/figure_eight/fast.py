"""Fast path of the MDP for the native figure-eight kernel (see svmix.envs.mdp).

Paper observations only. Leaders and followers are fixed slots and every vehicle is always
present, so observations, global state, reward terms and the V2V graph of a step are one
compiled pass over the kernel's (B, M) arrays, with the values of the generic functions in
mdp.py (bit for bit, except the order of the sums in the reward's speed term).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import (kernel_jit as figure_eight_jit, link_jit as figure_eight_link_jit,
               rules as figure_eight_rules)
from ...sim import formulas, threads
from .kernel_jit import step_envs

from ...envs import fast_step
from ...envs.fast_step import cache_depends_on, count_episode_ends
from ...envs import mdp
from ...envs.mdp import _EPS32, agent_graph


@njit(cache=True)
def _env_outputs(b, v, xy, rows, agents, lead, collided, vmax, half, vd, desired_gap,
                 penalty_coef, comm_range, obs, state, reward, speed, penalty, mean_speed,
                 v2v):
    M = v.shape[1]
    N = agents.shape[0]
    for m in range(M):
        state[b, 3 * m] = min(max(v[b, m] / vmax, -1.0), 1.0)
        state[b, 3 * m + 1] = min(max(xy[b, m, 0] / half, -1.0), 1.0)
        state[b, 3 * m + 2] = min(max(xy[b, m, 1] / half, -1.0), 1.0)
    for n in range(N):
        for j in range(9):
            obs[b, n, j] = state[b, rows[n, j]]
    # eq. (2): Flow's desired-velocity term minus the headway penalty, 0 on a collision
    cost = 0.0
    total = 0.0
    close = 0.0
    for m in range(M):
        dv = vd - v[b, m]
        cost += dv * dv
        total += v[b, m]
        if penalty_coef > 0:
            lm = lead[m]
            dx = xy[b, lm, 0] - xy[b, m, 0]
            dy = xy[b, lm, 1] - xy[b, m, 1]
            close += max(desired_gap - math.sqrt(dx * dx + dy * dy), 0.0)
    max_cost = vd * math.sqrt(float(M))
    speed[b] = max(max_cost - math.sqrt(cost), 0.0) / (max_cost + _EPS32)
    penalty[b] = penalty_coef * close
    reward[b] = 0.0 if collided[b] else speed[b] - penalty[b]
    mean_speed[b] = total / M
    for i in range(N):
        for j in range(N):
            dx = xy[b, agents[i], 0] - xy[b, agents[j], 0]
            dy = xy[b, agents[i], 1] - xy[b, agents[j], 1]
            v2v[b, i, j] = i != j and math.sqrt(dx * dx + dy * dy) <= comm_range


@njit(cache=True, nogil=True)
def _outputs(lo, hi, v, xy, rows, agents, lead, collided, vmax, half, vd, desired_gap,
             penalty_coef, comm_range, obs, state, reward, speed, penalty, mean_speed, v2v):
    for b in range(lo, hi):
        _env_outputs(b, v, xy, rows, agents, lead, collided, vmax, half, vd, desired_gap,
                     penalty_coef, comm_range, obs, state, reward, speed, penalty, mean_speed,
                     v2v)


@njit(cache=True)
def _step(x, v, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols, protect, scratch,
          gap, xy, time_s, dt, rows, agents, consts, obs, state, f, flags, v2v, t, acc,
          horizon):
    """One VecEnv step in one call: the kernel step (FigureEightKernel.step), the MDP
    outputs (_outputs) and the episode bookkeeping (fast_step). f rows: reward, speed
    term, headway penalty, mean speed; flags rows: rear-end, conflict, collided,
    terminated, truncated. Returns the number of envs whose episode ended."""
    B = x.shape[0]
    step_envs(0, B, x, v, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols, protect,
              scratch[0], scratch[1], scratch[2], scratch[3], gap, xy, flags[0], flags[1])
    for b in range(B):
        time_s[b] += dt
        flags[2, b] = flags[0, b] | flags[1, b]
        flags[3, b] = flags[2, b]
    vmax, half, vd, desired_gap, penalty_coef, comm_range = consts
    _outputs(0, B, v, xy, rows, agents, lead, flags[2], vmax, half, vd, desired_gap,
             penalty_coef, comm_range, obs, state, f[0], f[1], f[2], f[3], v2v)
    return count_episode_ends(t, acc, horizon, f[0], f[3], flags[3], flags[4])


cache_depends_on(_step, figure_eight_jit, figure_eight_rules, figure_eight_link_jit, formulas,
                 fast_step)


class FigureEightFast:
    """observe(k) -> (obs, state, mask); outputs(k, collided) -> the MDP quantities of a
    step. Fresh arrays each call (callers keep them), except the constant agent graph and
    mask, which are read-only."""

    def __init__(self, k):
        M, N, B = k.num_slots, k.num_agents, k.num_envs
        me = k.agent_vehicle[0]
        veh = np.stack([k.leader[0, me], me, k.follower[0, me]], axis=1)  # (N, 3)
        # observation entry j of agent n is state entry rows[n, j] (3 features per vehicle)
        self._rows = np.ascontiguousarray((3 * veh[:, :, None] + np.arange(3)).reshape(N, 9))
        self._agents = np.ascontiguousarray(me)
        self._lead = np.ascontiguousarray(k._lead_cols)
        self._graph = np.broadcast_to(agent_graph(np.ones((1, N), bool)), (B, N, N))
        self._mask = np.ones((B, N), bool)
        self._mask.setflags(write=False)
        self._split = threads.should_split(B, M)
        sc = k.scenario
        self._consts = (float(sc.speed_limit_mps), float(k.half_extent),
                        float(sc.desired_speed_mps), float(sc.desired_gap_m),
                        float(sc.penalty_coef), float(sc.comm_range_m))
        self._no_collision = np.zeros(B, dtype=bool)
        self._num_vehicles = np.full(B, M)  # every slot always holds a vehicle
        self._num_vehicles.setflags(write=False)
        self.fused = not self._split  # large batches split the kernel step over threads

    def _run(self, k, collided):
        B, N, M = k.num_envs, k.num_agents, k.num_slots
        obs = np.empty((B, N, 9), np.float32)
        state = np.empty((B, 3 * M), np.float32)
        reward, speed, penalty, mean_speed = (np.empty(B) for _ in range(4))
        v2v = np.empty((B, N, N), bool)
        args = (k.v, k.xy, self._rows, self._agents, self._lead, collided, *self._consts,
                obs, state, reward, speed, penalty, mean_speed, v2v)
        if self._split:
            threads.run_split(_outputs, B, *args)
        else:
            _outputs(0, B, *args)
        return obs, state, reward, speed, penalty, mean_speed, v2v

    def step(self, k, cmd, t, acc, horizon):
        """The kernel step and the MDP outputs of a VecEnv step in one compiled call (small
        batches; see VecEnv.step), drawing the kernel's noise as its step does. Returns
        (obs, state, reward, terminated, truncated, info, mask, number of episodes ended):
        fresh arrays (rows of a few), info as VecEnv.step's without "t" and the episode
        entries."""
        B, N, M = k.num_envs, k.num_agents, k.num_slots
        sc = k.scenario
        use_cmd = cmd is not None
        cmd = np.ascontiguousarray(cmd) if use_cmd else k._no_cmd  # (B, N) float64, checked
        use_noise = sc.human_noise_std > 0
        nsub = sc.sim_substeps
        noise = k.rng.standard_normal((nsub, B, M)) if use_noise else k._no_noise
        obs = np.empty((B, N, 9), np.float32)
        state = np.empty((B, 3 * M), np.float32)
        f = np.empty((4, B))
        flags = np.empty((5, B), bool)
        v2v = np.empty((B, N, N), bool)
        n_done = _step(k.x, k.v, k.time_in_junction, cmd, use_cmd, noise, use_noise, nsub,
                       k._params, self._lead, k._rl_cols, k._protect, k._scratch, k.gap, k.xy,
                       k.time_s, sc.dt_s, self._rows, self._agents, self._consts, obs, state,
                       f, flags, v2v, t, acc, horizon)
        none = k._no_events
        info = {"reward_terms": {"speed": f[1], "headway_penalty": f[2]}, "mean_speed": f[3],
                "num_vehicles": self._num_vehicles, "collided": flags[2],
                "rear_end": flags[0], "conflict": flags[1], "inserted": none,
                "exited": none, "waiting": none, "agent_graph": self._graph,
                "v2v_graph": v2v}
        return obs, state, f[0], flags[3], flags[4], info, self._mask, n_done

    def observe(self, k):
        obs, state, *_ = self._run(k, self._no_collision)
        return obs, state, self._mask

    def outputs(self, k, collided, waiting=None):
        """(obs, state, mask, reward terms, mean speed, agent graph, V2V graph)."""
        obs, state, reward, speed, penalty, mean_speed, v2v = self._run(k, collided)
        terms = {"reward": reward, "speed": speed, "headway_penalty": penalty}
        return obs, state, self._mask, terms, mean_speed, self._graph, v2v

    def rewards(self, k, collided, waiting=None):
        _, _, reward, speed, penalty, mean_speed, _ = self._run(k, collided)
        return {"reward": reward, "speed": speed, "headway_penalty": penalty}, mean_speed

    def graphs(self, k, mask):
        return self._graph, self._run(k, self._no_collision)[-1]


class FigureEightCrossingFast:
    """FigureEightFast for ``obs_mode="crossing"``: the same outputs, with each agent's
    crossing foe (mdp.crossing_foe) appended to its observation, read from the state the
    compiled pass wrote (the state holds every vehicle's clipped (v, x, y))."""

    def __init__(self, k):
        self._paper = FigureEightFast(k)
        self.fused = self._paper.fused

    @staticmethod
    def _with_foe(k, obs, state):
        feats = state.reshape(k.num_envs, k.num_slots, 3)
        foe = mdp._gather(feats, mdp.crossing_foe(k)).astype(np.float32)
        return np.concatenate([obs, foe], axis=-1)

    def step(self, k, cmd, t, acc, horizon):
        obs, state, *rest = self._paper.step(k, cmd, t, acc, horizon)
        return (self._with_foe(k, obs, state), state, *rest)

    def observe(self, k):
        obs, state, mask = self._paper.observe(k)
        return self._with_foe(k, obs, state), state, mask

    def outputs(self, k, collided, waiting=None):
        obs, state, *rest = self._paper.outputs(k, collided, waiting)
        return (self._with_foe(k, obs, state), state, *rest)

    def rewards(self, k, collided, waiting=None):
        return self._paper.rewards(k, collided, waiting)

    def graphs(self, k, mask):
        return self._paper.graphs(k, mask)
