"""A mixer defined outside svmix, registered and trained as a population of seeds.

The mixer: V_tot = sum_i softmax(w(s))_i V_i over the present agents, the weights a linear
function of the global state. Registering it makes ``softmax`` an ``--algo`` of
``svmix train``, solo or with ``--seeds`` (the members share one process; the population
runs this forward for every member at once through torch.func.vmap).

    python examples/custom_mixer.py --runs-dir DIR            # 2 seeds x 2 episodes
    python examples/custom_mixer.py --runs-dir DIR --episodes 300 --seeds 0-9
"""

from __future__ import annotations

import argparse

import torch
from torch import nn

from svmix.cli import main as svmix_main
from svmix.nn.mixers import Mixer, register_mixer


@register_mixer("softmax")
class SoftmaxMixer(Mixer):
    """V_tot = sum_i softmax(W s + b)_i V_i, the softmax over present agents only."""

    def __init__(self, num_agents, state_dim, obs_dim=None):
        super().__init__(num_agents, state_dim, obs_dim)
        self.weights = nn.Linear(state_dim, num_agents)

    def forward(self, values, state, mask=None, obs=None):
        mask = self._mask(values, mask)
        logits = self.weights(state).masked_fill(~mask, float("-inf"))
        # no agent present: all -inf; zero logits keep softmax finite, the mask zeroes it
        logits = torch.where(mask.any(-1, keepdim=True), logits, 0.0)
        w = torch.softmax(logits, dim=-1)
        return (w * torch.where(mask, values, 0.0)).sum(-1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs-dir", required=True, help="where the member run folders go")
    ap.add_argument("--seeds", default="0-1")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--scenario", default="figureeight1")
    args = ap.parse_args(argv)
    return svmix_main(["train", "--algo", "softmax", "--scenario", args.scenario,
                       "--seeds", args.seeds, "--episodes", str(args.episodes),
                       "--runs-dir", args.runs_dir, "--no-progress"])


if __name__ == "__main__":
    raise SystemExit(main())
