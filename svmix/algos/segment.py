"""A segment of Algorithm 1 (N_batch time steps of B envs) and its returns: the episode
flags, the rows that bootstrap, and the discounted returns G_j, shared by every PPO learner."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from .losses import discounted_returns

__all__ = ["Segment", "episode_flags", "bootstrap_rows", "segment_returns"]


@dataclass
class Segment:
    """One batch B of Algorithm 1, time-major: T <= N_batch steps of B envs.

    obs (T,B,N,d), state (T,B,S), mask (T,B,N) bool: o_t; actions (T,B,N) raw Gaussian
    samples (before the env's clipping) and logp (T,B,N) their log-probs at collection;
    rewards (T,B); terminated/truncated (T,B) bool, kept apart; next_obs/next_state/next_mask:
    o_{t+1} of the same episode (the final observation where the episode ended, not the
    auto-reset one); valid (T,B) bool, False for steps of an env whose episode of this round
    had already ended (those rows are padding and weigh nothing); graph (B,N,N) bool or None,
    the V2V communication graph after the segment's last step (FIRL's consensus graph).
    """

    obs: torch.Tensor
    state: torch.Tensor
    mask: torch.Tensor
    actions: torch.Tensor
    logp: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    next_obs: torch.Tensor
    next_state: torch.Tensor
    next_mask: torch.Tensor
    valid: torch.Tensor = field(default=None)  # type: ignore[assignment]
    graph: torch.Tensor | None = None  #: (B,N,N) bool V2V graph G_t after the last step

    def __post_init__(self) -> None:
        if self.valid is None:
            self.valid = torch.ones(self.rewards.shape, dtype=torch.bool)


def episode_flags(seg: Segment, bootstrap_truncation: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """(stop, cut) (T,B) bool: rows whose return has no successor term / bootstraps instead."""
    term = seg.terminated.bool()
    trunc = seg.truncated.bool() & ~term
    if not bootstrap_truncation:
        # The paper's done: the horizon counts as terminal.
        return term | trunc, torch.zeros_like(trunc)
    return term, trunc


def bootstrap_rows(seg: Segment, bootstrap_truncation: bool) -> torch.Tensor:
    """(T,B) bool, rows whose return reads V_tot(o_{t+1}): the last row unless its episode
    ended there, and (with ``bootstrap_truncation``) rows that hit the horizon."""
    stop, cut = episode_flags(seg, bootstrap_truncation)
    need = cut.clone()
    need[-1] |= ~stop[-1]
    return need & seg.valid


def segment_returns(
    seg: Segment,
    next_values: torch.Tensor,
    gamma: float,
    bootstrap_truncation: bool,
) -> torch.Tensor:
    """Returns G_j (T,B) of a segment (paper eq. (advantage_in_batch) with done).

    Args:
        seg: the segment.
        next_values: (T,B) detached V_tot(o_{t+1}); read only at :func:`bootstrap_rows`.
        gamma: discount.
        bootstrap_truncation: False = the paper's ``done = 1 at t = T`` (no bootstrap at the
            horizon); True = a time limit is not terminal, bootstrap V_tot(final obs).

    A collision (terminated) never bootstraps. Every episode end also stops the sum from
    running into the rows that follow it (the next episode, or padding).
    """
    stop, cut = episode_flags(seg, bootstrap_truncation)
    return discounted_returns(seg.rewards, stop, next_values, gamma, truncated=cut)
