"""FIRL baseline (paper Section V): independent PPO agents with periodic consensus.

Between consensus rounds every agent is an independent PPO learner (:class:`IndependentPPO`:
own actor and critic, critic trained on the global reward, own advantage and ratio). Every
``tau`` updates (one update = one segment), the agents mix their parameters over a graph
(``config.firl_graph``); the paper "combines federated learning with consensus algorithm" and
"concentrates on a specified graph for consensus":

- ``v2v`` (default): the V2V communication graph G_t at that moment (agents within the
  scenario's communication range; for B > 1 parallel envs an edge of any env's G_t), one
  Metropolis-Hastings consensus step (:mod:`svmix.algos.consensus`): every agent sends its
  parameters to each neighbour and sets theta_i = sum_j W_ij theta_j. The mean over agents is
  kept; agents agree only as far as the graph lets them.
- ``ring``: the same step over the fixed ring 0-1-...-N-1-0.
- ``complete``: FedAvg through a virtual central agent (this module's behaviour before the
  graph option): each agent uploads its parameter change Delta_i = theta_i - theta_ref since
  the last round, the centre averages them and every agent sets theta_i = theta_ref +
  Delta_bar (= the mean of the theta_i), which becomes the next theta_ref. All agents are
  identical after every round, so with tau small this is close to parameter sharing.

What is sent: ``v2v``/``ring`` send N_para numbers per directed edge (a neighbour that keeps
the last values it received could take the change instead: the same count); ``complete``
sends N_para per agent (the uploads; the paper's overhead N*N_para/tau counts uploads only).
``numbers_sent`` accumulates what was actually sent; the run's communication overhead is that
total per update.

Choices the paper leaves open: all agents start from one common model (agent 0's
initialisation, broadcast once), since mixing separately initialised networks mixes
unrelated features; each agent keeps its own Adam moments (only parameters are sent); the
ValueNorm statistics (tuned preset) are per agent and not mixed. With ``tau`` larger than
the number of updates nothing is ever mixed and FIRL is IPPO from a common initialisation.
"""

from __future__ import annotations

import torch

from .consensus import GRAPHS, complete_graph, metropolis_hastings_weights, mix, ring_graph
from .ippo import IndependentPPO

__all__ = ["FIRL"]


class FIRL(IndependentPPO):
    """IndependentPPO plus a consensus round every ``config.tau`` updates."""

    def __init__(self, config, num_agents: int, obs_dim: int, state_dim: int) -> None:
        if config.share_parameters:
            raise ValueError("firl needs per-agent parameters (share_parameters=False): with "
                             "one shared set there is nothing to average")
        super().__init__(config, num_agents, obs_dim, state_dim)
        if config.firl_graph not in GRAPHS:
            raise ValueError(f"firl_graph={config.firl_graph!r} is invalid: must be one of {GRAPHS}")
        self.tau = int(config.tau)
        self.graph_kind = config.firl_graph
        self.updates_done = 0  #: local updates since training started
        self.consensus_rounds = 0
        self.numbers_sent = 0  #: scalars sent by all agents over all consensus rounds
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

    def consensus_graph(self, v2v: torch.Tensor | None) -> torch.Tensor:
        """(N, N) bool graph of this round; ``v2v`` (B, N, N) or (N, N), G_t of the envs."""
        n = self.num_agents
        if self.graph_kind == "ring":
            return ring_graph(n)
        if self.graph_kind == "complete":
            return complete_graph(n)
        if v2v is None:
            raise ValueError("firl_graph='v2v' needs the segment's V2V graph (segment.graph)")
        g = torch.as_tensor(v2v).to(torch.bool)
        return g.reshape(-1, n, n).any(0) if g.dim() == 3 else g

    @torch.no_grad()
    def consensus(self, v2v: torch.Tensor | None = None) -> None:
        """One round over this round's graph (see the module docstring)."""
        if self.graph_kind == "complete":
            for p, ref in zip(self.shared_parameters(), self._references()):
                delta = p - ref  # (N, ...): row i is agent i's upload
                ref += delta.mean(0)
                p.copy_(ref.expand_as(p))
            self.numbers_sent += self.num_agents * self.n_para
        else:
            adj = self.consensus_graph(v2v)
            w = metropolis_hastings_weights(adj)
            for p in self.shared_parameters():
                p.copy_(mix(w, p))
            sym = (adj | adj.t()) & ~torch.eye(self.num_agents, dtype=torch.bool)
            self.numbers_sent += int(sym.sum()) * self.n_para
        self.consensus_rounds += 1

    def update(self, seg) -> dict[str, float]:
        logs = super().update(seg)
        self.updates_done += 1
        if self.updates_done % self.tau == 0:
            self.consensus(getattr(seg, "graph", None))
        logs["consensus_rounds"] = float(self.consensus_rounds)
        return logs

    def checkpoint_state(self) -> dict:
        return {**super().checkpoint_state(),
                "firl": {"updates_done": self.updates_done,
                         "consensus_rounds": self.consensus_rounds, "tau": self.tau,
                         "numbers_sent": self.numbers_sent}}

    def load_checkpoint_state(self, d: dict) -> None:
        super().load_checkpoint_state(d)
        self.updates_done = int(d["firl"]["updates_done"])
        self.consensus_rounds = int(d["firl"]["consensus_rounds"])
        self.numbers_sent = int(d["firl"].get("numbers_sent", 0))
