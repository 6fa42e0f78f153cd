"""Collecting experience for Algorithm 1 and running test episodes.

A training *round* starts B episodes together (``env.reset()``) and runs until each of them
has ended once. The learner is updated whenever N_batch time steps are stored or the round's
episodes have all ended (Algorithm 1: ``counter = N_batch or done``). An env whose episode
ended early (a collision) is auto-reset by the VecEnv and keeps stepping until the round is
over; those steps are stored as padding (``valid = False``) so every round is exactly B whole
episodes that started together, which keeps episode counting, evaluation points and resume
points simple. With B = 1 (the paper's protocol) there is never any padding.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from .segment import Segment
from .vd_ppo import VDPPO

__all__ = ["train_round", "evaluate", "episode_record", "TestTally", "current_mask", "successor",
           "learner_rewards"]


def current_mask(env) -> np.ndarray:
    """(B,N) agent mask of the env's current observation.

    VecEnv.step returns obs and state but not the mask (reset does); it is the kernel's
    slot assignment, exactly what VecEnv._observe returns.
    """
    return env.kernel.agent_vehicle >= 0


def successor(done: np.ndarray, obs: np.ndarray, state: np.ndarray, mask: np.ndarray,
              info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """o_{t+1} (obs, state, mask) of each env's transition: where an episode ended (``done``),
    its final observation, not the first one of the episode the VecEnv auto-reset into."""
    if not done.any():
        return obs, state, mask
    d2 = done[:, None]
    return (np.where(done[:, None, None], info["final_obs"], obs),
            np.where(d2, info["final_state"], state), np.where(d2, info["final_mask"], mask))


def learner_rewards(reward: np.ndarray, terminated: np.ndarray, config) -> np.ndarray:
    """The rewards a learner's segment stores: the env's, less ``config.collision_penalty``
    at a collision's step. A collision already ends the episode with reward 0, so the only
    cost a learner sees is the return it loses; the penalty makes that loss explicit. It
    is training-only: episode returns, tests and U stay Flow's."""
    c = getattr(config, "collision_penalty", 0.0)
    return reward - c * terminated if c else reward


def episode_record(info: dict, b: int, terminated: np.ndarray) -> dict:
    """Per-episode numbers of env b from the step info where its episode ended."""
    return {
        "utility": float(info["episode_utility"][b]),
        "mean_speed": float(info["episode_mean_speed"][b]),
        "collided": int(bool(terminated[b])),
        "length": int(info["episode_length"][b]),
    }


class TestTally:
    """What a test episode reports beyond U, accumulated step by step: U's two reward terms
    (each summed and divided by L, as U is), the vehicles that left the network and those
    still waiting to enter at the end (merge; 0 on the figure eight), and what kind of
    collision ended it: at the crossing / merge zone, or rear-end (both 0 without one)."""

    def __init__(self, env) -> None:
        B = env.num_envs
        self.horizon = env.horizon
        self.speed = np.zeros(B)
        self.penalty = np.zeros(B)
        self.exited = np.zeros(B, np.int64)
        self.waiting = np.zeros(B, np.int64)
        self.conflict = np.zeros(B, bool)
        self.rear_end = np.zeros(B, bool)

    def add(self, info: dict, terminated: np.ndarray, pending: np.ndarray) -> None:
        counted = pending & ~terminated  # a collision's step earns no reward
        terms = info["reward_terms"]
        self.speed += np.where(counted, terms["speed"], 0.0)
        self.penalty += np.where(counted, terms["headway_penalty"], 0.0)
        self.exited += np.where(pending, info["exited"], 0)
        self.waiting = np.where(pending, info["waiting"], self.waiting)
        ended = pending & terminated
        self.conflict |= ended & info["conflict"]
        self.rear_end |= ended & info["rear_end"]

    def record(self, b: int) -> dict:
        return {"speed_term": float(self.speed[b] / self.horizon),
                "headway_penalty": float(self.penalty[b] / self.horizon),
                "exited": int(self.exited[b]), "waiting_end": int(self.waiting[b]),
                "conflict_collision": int(self.conflict[b]),
                "rear_end_collision": int(self.rear_end[b])}


class _Buffer:
    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {}

    def add(self, **arrays: np.ndarray) -> None:
        for k, v in arrays.items():
            self.rows.setdefault(k, []).append(np.asarray(v))

    def __len__(self) -> int:
        return len(self.rows.get("rewards", []))

    def segment(self) -> Segment:
        t = {k: torch.as_tensor(np.stack(v)) for k, v in self.rows.items()}
        f32 = lambda x: x.to(torch.float32)  # noqa: E731 - the env's float64 rewards/actions
        seg = Segment(obs=f32(t["obs"]), state=f32(t["state"]), mask=t["mask"].bool(),
                      actions=f32(t["actions"]), logp=f32(t["logp"]), rewards=f32(t["rewards"]),
                      terminated=t["terminated"].bool(), truncated=t["truncated"].bool(),
                      next_obs=f32(t["next_obs"]), next_state=f32(t["next_state"]),
                      next_mask=t["next_mask"].bool(), valid=t["valid"].bool())
        self.rows = {}
        return seg


def train_round(learner: VDPPO, env) -> tuple[list[dict], list[dict], int]:
    """Run one round of B training episodes with updates.

    Returns (episodes: B dicts with return/utility/mean_speed/collided/length, in env order;
    updates: one dict of losses per update; env_steps: B x steps stepped).
    """
    B = env.num_envs
    obs, state, mask = env.reset()
    active = np.ones(B, dtype=bool)
    ep_return = np.zeros(B)
    episodes: list[dict | None] = [None] * B
    updates: list[dict] = []
    buf = _Buffer()
    steps = 0
    while active.any():
        actions, logp = learner.act(obs)
        nobs, nstate, reward, term, trunc, info = env.step(learner.env_actions(actions))
        nmask = current_mask(env)
        steps += B
        done = term | trunc
        next_obs, next_state, next_mask = successor(done, nobs, nstate, nmask, info)
        buf.add(obs=obs, state=state, mask=mask, actions=actions, logp=logp,
                rewards=learner_rewards(reward, term, learner.config),
                terminated=term, truncated=trunc, next_obs=next_obs, next_state=next_state,
                next_mask=next_mask, valid=active.copy())
        ep_return += np.where(active, reward, 0.0)
        for b in np.flatnonzero(done & active):
            episodes[b] = {"return": float(ep_return[b]), **episode_record(info, b, term)}
        active &= ~done
        obs, state, mask = nobs, nstate, nmask
        if len(buf) == learner.config.batch_size or not active.any():
            seg = buf.segment()
            # G_t at the update's moment, for learners that communicate over it (FIRL).
            seg.graph = torch.as_tensor(np.asarray(info["v2v_graph"], dtype=bool))
            updates.append(learner.update(seg))
    return episodes, updates, steps  # type: ignore[return-value]


def evaluate(act: Callable[[np.ndarray], np.ndarray | None], env) -> list[dict]:
    """One test episode per env of ``env`` (reset first), actions from ``act(obs)``.

    Returns one record per env (utility, mean_speed, collided, length and TestTally's), in
    env order.
    """
    B = env.num_envs
    obs, _, _ = env.reset()
    pending = np.ones(B, dtype=bool)
    out: list[dict | None] = [None] * B
    tally = TestTally(env)
    while pending.any():
        obs, _, _, term, trunc, info = env.step(act(obs))
        tally.add(info, term, pending)
        for b in np.flatnonzero((term | trunc) & pending):
            out[b] = {**episode_record(info, b, term), **tally.record(b)}
        pending &= ~(term | trunc)
    return out  # type: ignore[return-value]
