"""The names the parsers show, without importing torch.

The mixer registry and the presets live in modules that import torch (about a second), and
building `svmix`'s parser must not: `svmix --help` and every subcommand's `--help` stay
fast. So the built-in names are spelt out here, and tests/test_startup.py checks they equal
the registry's and the preset module's. (The learner flags and their defaults come from the
torch-free svmix.algos.vd_config.LearnerFields.) A mixer registered later
(``register_mixer``) is still a valid ``--algo``: :class:`AlgoChoices` asks the registry
about any name it does not know.
"""

from __future__ import annotations

import sys
from typing import Iterator

#: svmix.algos.registry.algo_names() with only the built-in mixers registered
BUILTIN_ALGOS = ("central", "mgan", "qmix", "svmix", "vdn", "vmix", "ippo", "firl", "mappo",
                 "idm")

#: svmix.algos.presets.PRESETS
PRESET_NAMES = ("paper", "tuned")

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
