"""FIRL baseline (paper Section V): independent PPO agents with periodic federated consensus.

Between consensus rounds every agent is an independent PPO learner (:class:`IndependentPPO`:
own actor and critic, critic trained on the global reward, own advantage and ratio). Every
``tau`` updates (one update = one segment of N_batch samples, N_epoch epochs, as in the
paper's overhead accounting) each agent uploads the *parameter change* it accumulated since
the last consensus, Delta_i = theta_i - theta_ref, to a virtual central agent; the centre
averages them and sends back Delta_bar, and every agent sets theta_i = theta_ref + Delta_bar
(= the mean of the theta_i), which becomes the next theta_ref. Right after a round all agents
hold identical actor and critic parameters; the local updates in between make them drift.

Why the parameter change, not the gradient (the paper says "gradient"): with tau local
updates, each of N_epoch Adam steps, there is no single gradient that summarises the local
work; the accumulated change is exactly that sum of applied steps, has the same size as one
gradient (N_para numbers, so the overhead N*N_para/tau is unchanged), and averaging it after
tau local steps is FedAvg with the virtual central agent as server. Averaging only the last
raw gradient would throw the agents' local progress away; averaging every step would make the
agents identical always and cost N*N_para per update instead of per tau updates.

Choices the paper leaves open: all agents start from one common model (the central agent's
initial model, here agent 0's initialisation, broadcast once), since averaging separately
initialised networks mixes unrelated features; each agent keeps its own Adam moments across
rounds (only parameters are sent); the average is unweighted over all N agents.
"""

from __future__ import annotations

import torch

from .ippo import IndependentPPO

__all__ = ["FIRL"]


class FIRL(IndependentPPO):
    """IndependentPPO plus a consensus round every ``config.tau`` updates."""

    def __init__(self, config, num_agents: int, obs_dim: int, state_dim: int) -> None:
        if config.share_parameters:
            raise ValueError("firl needs per-agent parameters (share_parameters=False): with "
                             "one shared set there is nothing to average")
        super().__init__(config, num_agents, obs_dim, state_dim)
        self.tau = int(config.tau)
        self.updates_done = 0  #: local updates since training started
        self.consensus_rounds = 0
        with torch.no_grad():
            for p in self.shared_parameters():
                p.copy_(p[:1].expand_as(p))
        # theta_ref, one agent's copy per parameter: buffers, so checkpoints carry them.
        for i, p in enumerate(self.shared_parameters()):
            self.register_buffer(f"consensus_ref_{i}", p[0].detach().clone())

    def shared_parameters(self) -> list[torch.nn.Parameter]:
        """What each agent uploads and receives: its whole actor and critic."""
        return [*self.actor.parameters(), *self.critic.parameters()]

    def _references(self) -> list[torch.Tensor]:
        n = len(self.shared_parameters())
        return [getattr(self, f"consensus_ref_{i}") for i in range(n)]

    @property
    def n_para(self) -> int:
        """N_para: the number of scalars one agent sends per consensus round."""
        return sum(p[0].numel() for p in self.shared_parameters())

    @torch.no_grad()
    def consensus(self) -> None:
        """One round: upload Delta_i, average at the centre, broadcast, move theta_ref."""
        for p, ref in zip(self.shared_parameters(), self._references()):
            delta = p - ref  # (N, ...): row i is agent i's upload
            ref += delta.mean(0)
            p.copy_(ref.expand_as(p))
        self.consensus_rounds += 1

    def update(self, seg) -> dict[str, float]:
        logs = super().update(seg)
        self.updates_done += 1
        if self.updates_done % self.tau == 0:
            self.consensus()
        logs["consensus_rounds"] = float(self.consensus_rounds)
        return logs

    def checkpoint_state(self) -> dict:
        return {**super().checkpoint_state(),
                "firl": {"updates_done": self.updates_done,
                         "consensus_rounds": self.consensus_rounds, "tau": self.tau}}

    def load_checkpoint_state(self, d: dict) -> None:
        super().load_checkpoint_state(d)
        self.updates_done = int(d["firl"]["updates_done"])
        self.consensus_rounds = int(d["firl"]["consensus_rounds"])
