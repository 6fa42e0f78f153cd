"""Neural-network building blocks: per-agent actors/critics, the SGNN and the mixers.

Nothing here knows about roads: inputs are per-agent tensors with an agent mask.
"""

from .agents import AgentCritic, AgentMLP, BatchedLinear, GaussianActor, parameter_count_per_agent
from .mixers import MIXERS, Mixer, make_mixer, register_mixer
from .sgnn import SGNN, complete_adjacency, expected_shift, sample_res_adjacency

__all__ = [
    "AgentCritic",
    "AgentMLP",
    "BatchedLinear",
    "GaussianActor",
    "parameter_count_per_agent",
    "MIXERS",
    "Mixer",
    "make_mixer",
    "register_mixer",
    "SGNN",
    "complete_adjacency",
    "expected_shift",
    "sample_res_adjacency",
]
