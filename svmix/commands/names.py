"""The names and defaults the parsers show, without importing torch.

The mixer registry, the presets and the learner config live in modules that import torch
(about a second), and building `svmix`'s parser must not: `svmix --help` and every
subcommand's `--help` stay fast. So the built-in values are spelt out here, and
tests/test_startup.py checks they equal the registry's, preset module's and
LearnerConfig's. A mixer registered later (``register_mixer``) is still a valid ``--algo``:
:class:`AlgoChoices` asks the registry about any name it does not know.
"""

from __future__ import annotations

import sys
from typing import Iterator

#: svmix.algos.registry.algo_names() with only the built-in mixers registered
BUILTIN_ALGOS = ("central", "mgan", "qmix", "svmix", "vdn", "vmix", "ippo", "firl", "mappo",
                 "idm")

#: svmix.algos.presets.PRESETS
PRESET_NAMES = ("paper", "tuned")

#: LearnerConfig() (the paper preset) for the learner fields `svmix train` has flags for
PAPER_LEARNER_DEFAULTS = {
    "lr_actor": 0.0003, "lr_value": 0.001, "batch_size": 256, "epochs": 4, "num_filters": 32,
    "order": 3, "keep_prob": 0.7, "gamma": 0.99, "clip_eps": 0.2, "max_grad_norm": 0.5,
    "embed_dim": 32, "entropy_coef": 0.0, "log_std_init": 0.0, "shift": "adjacency",
    "tau": 10, "minibatches": 1, "advantage": "nstep", "gae_lambda": 0.95,
    "action_dist": "gaussian", "firl_graph": "v2v", "collision_penalty": 0.0,
}


def _registry_loaded() -> bool:
    return "svmix.nn.mixers" in sys.modules  # then torch is loaded already: asking is cheap


class AlgoChoices:
    """argparse ``choices`` for ``--algo``: the built-in names without importing torch; a
    name it does not know is looked up in the mixer registry (a late-registered mixer is an
    algo). Listing (--help, the invalid-choice error) shows the registry's names once it is
    loaded, else the built-in ones."""

    def __contains__(self, name: object) -> bool:
        if name in BUILTIN_ALGOS:
            return True
        # not built in: a mixer added to svmix/nn/mixers.py or registered since (this loads
        # torch, which training that name needs anyway)
        from ..algos.registry import algo_names
        return name in algo_names()

    def __iter__(self) -> Iterator[str]:
        if _registry_loaded():
            from ..algos.registry import algo_names
            return iter(algo_names())
        return iter(BUILTIN_ALGOS)

    def __len__(self) -> int:
        return sum(1 for _ in self)
