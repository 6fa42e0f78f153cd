"""Rounds and test episodes of a population (algos.rollout's, every member at once).

Members step in lock-step: one batched forward pass acts for every member still in its
round, then each member's env steps (its own env, seeded as its solo run's), and every
member whose segment is complete (N_batch steps, or its round's end) is updated, all of them
in one batched update. A member's round is exactly its solo round: the same segment
boundaries, the same draws in the same order. A member whose round ends first (a collision
with B = 1) waits, without stepping, until every member's round has ended, so all members
start their next round together and reach their evaluation points together.
"""

from __future__ import annotations

import numpy as np
import torch

from ..rollout import TestTally, _Buffer, current_mask, episode_record, learner_rewards, successor
from .learner import PopulationLearner

__all__ = ["population_round", "population_evaluate"]


def population_round(L: PopulationLearner, envs: dict[int, object], members: list[int]
                     ) -> dict[int, tuple[list[dict], list[dict], int]]:
    """One training round for each member in ``members`` (indices into the population),
    each on ``envs[k]``; returns {k: (episodes, updates, env_steps)} as
    :func:`svmix.algos.rollout.train_round` returns them for a solo learner."""
    S = len(members)
    bs = L.config.batch_size
    first = [envs[k].reset() for k in members]
    obs = [f[0] for f in first]
    state = [f[1] for f in first]
    mask = [f[2] for f in first]
    B = obs[0].shape[0]
    active = np.ones((S, B), dtype=bool)
    ep_return = np.zeros((S, B))
    episodes: list[list] = [[None] * B for _ in range(S)]
    updates: list[list[dict]] = [[] for _ in range(S)]
    bufs = [_Buffer() for _ in range(S)]
    steps = [0] * S
    graphs: list = [None] * S
    running = np.ones(S, dtype=bool)
    run = list(range(S))  # the members still in their round (kept in step with running)
    while run:
        stacked = obs[0][None] if S == 1 else np.stack(obs)  # a view, for one member
        samples, logp = L.act(stacked, members, draw=running)
        env_a = L.env_actions(samples)
        ready = []
        for i in run:
            j = i
            env = envs[members[i]]
            nobs, nstate, reward, term, trunc, info = env.step(env_a[j])
            nmask = current_mask(env)
            steps[i] += B
            done = term | trunc
            next_obs, next_state, next_mask = successor(done, nobs, nstate, nmask, info)
            bufs[i].add(obs=obs[i], state=state[i], mask=mask[i], actions=samples[j],
                        logp=logp[j], rewards=learner_rewards(reward, term, L.config),
                        terminated=term, truncated=trunc,
                        next_obs=next_obs, next_state=next_state, next_mask=next_mask,
                        valid=active[i].copy())
            ep_return[i] += np.where(active[i], reward, 0.0)
            for b in np.flatnonzero(done & active[i]):
                episodes[i][b] = {"return": float(ep_return[i, b]),
                                  **episode_record(info, b, term)}
            active[i] &= ~done
            obs[i], state[i], mask[i] = nobs, nstate, nmask
            if len(bufs[i]) == bs or not active[i].any():
                ready.append(i)
                graphs[i] = info["v2v_graph"]
        # Members whose segments are complete update together (all of one length: they
        # started the round together and cut at the same N_batch multiples or ended now).
        by_len: dict[int, list[int]] = {}
        for i in ready:
            by_len.setdefault(len(bufs[i]), []).append(i)
        for group in by_len.values():
            segs = []
            for i in group:
                seg = bufs[i].segment()
                seg.graph = torch.as_tensor(np.asarray(graphs[i], dtype=bool))
                segs.append(seg)
            for i, lg in zip(group, L.update([members[i] for i in group], segs)):
                updates[i].append(lg)
        if any(not active[i].any() for i in run):
            for i in run:
                running[i] = active[i].any()
            run = [i for i in run if running[i]]
    return {k: (episodes[i], updates[i], steps[i]) for i, k in enumerate(members)}


def population_evaluate(L: PopulationLearner, eval_envs: dict[int, object], members: list[int]
                        ) -> dict[int, list[dict]]:
    """One deterministic test episode per env of each member's test env (reset first, as
    :func:`svmix.algos.rollout.evaluate`); returns {k: records in env order}."""
    obs = {k: eval_envs[k].reset()[0] for k in members}
    pending = {k: np.ones(eval_envs[k].num_envs, dtype=bool) for k in members}
    out = {k: [None] * eval_envs[k].num_envs for k in members}
    tally = {k: TestTally(eval_envs[k]) for k in members}
    while any(p.any() for p in pending.values()):
        live = [k for k in members if pending[k].any()]
        actions, _ = L.act(np.stack([obs[k] for k in live]), live, deterministic=True)
        for j, k in enumerate(live):
            obs[k], _, _, term, trunc, info = eval_envs[k].step(actions[j])
            tally[k].add(info, term, pending[k])
            for b in np.flatnonzero((term | trunc) & pending[k]):
                out[k][b] = {**episode_record(info, b, term), **tally[k].record(b)}
            pending[k] &= ~(term | trunc)
    return out
