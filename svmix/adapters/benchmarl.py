"""BenchMARL tasks for svmix's scenarios (extra `svmix[benchmarl]`), over the TorchRL adapter.

`SvmixTask.FIGUREEIGHT1.get_task()` (or any preset: FIGUREEIGHT0-2, MERGE0-2) is a BenchMARL
task, so BenchMARL's own experiment runner trains its algorithms (MAPPO, IPPO, QMIX, VDN,
MADDPG, ...) on svmix:

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from svmix.adapters.benchmarl import SvmixTask

    Experiment(task=SvmixTask.MERGE1.get_task(), algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

One group, "agents", holds all N agent slots; every agent receives the team reward and the
global state is offered to centralised critics (MAPPO) and mixers (QMIX, VDN). Actions are
continuous (one acceleration in m/s^2); discrete-action algorithms are not supported. The
task config holds scenario overrides (e.g. {"horizon_steps": 300}); the agent mask and U are in
the environment's output (see svmix.adapters.torchrl) but not among the model inputs.
"""

from __future__ import annotations

from typing import Any, Callable

from ..registry import benchmark_names, get_scenario
from ._extras import require

# BenchMARL first: without it the error names the benchmarl extra (which brings TorchRL too)
_common = require("benchmarl.environments.common", "benchmarl")

from .torchrl import GROUP, SvmixTorchRLEnv  # noqa: E402

__all__ = ["SvmixTask", "SvmixTaskClass"]


class SvmixTaskClass(_common.TaskClass):
    """The BenchMARL TaskClass of an svmix preset; config = scenario overrides."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], SvmixTorchRLEnv]:
        if not continuous_actions:
            raise ValueError("svmix tasks have continuous actions (accelerations) only: use "
                             "an algorithm with continuous actions")
        name, overrides = self.name.lower(), dict(self.config)
        return lambda: SvmixTorchRLEnv(name, num_envs=num_envs, seed=seed, device=device,
                                       **overrides)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env) -> bool:
        return False

    def max_steps(self, env) -> int:
        return env.scenario.horizon_steps

    def group_map(self, env) -> dict[str, list[str]]:
        return {GROUP: list(env.agent_names)}

    def observation_spec(self, env):
        spec = _only(env.full_observation_spec_unbatched.clone(), GROUP)
        _only(spec[GROUP], "observation")
        return spec

    def info_spec(self, env):
        return None

    def state_spec(self, env):
        return _only(env.full_observation_spec_unbatched.clone(), "state")

    def action_spec(self, env):
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env):
        return None

    @staticmethod
    def env_name() -> str:
        return "svmix"

    @staticmethod
    def log_info(batch) -> dict[str, float]:
        """U and mean speed of the episodes that ended in a collected batch (BenchMARL logs
        them next to its rewards)."""
        done = batch.get(("next", "done"))
        if not done.any():
            return {}
        return {name: float(batch.get(("next", name))[done].mean())
                for name in ("episode_utility", "episode_mean_speed")}


def _only(spec, key: str):
    """Drop every entry of a Composite spec but `key` (in place; older TorchRL has no
    Composite.select)."""
    for k in list(spec.keys()):
        if k != key:
            del spec[k]
    return spec


class _SvmixTasks(_common.Task):
    """svmix's benchmarks as BenchMARL tasks. `get_task(config)` takes scenario overrides;
    `get_task()` uses none (BenchMARL ships no yaml for svmix)."""

    @staticmethod
    def associated_class():
        return SvmixTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> SvmixTaskClass:
        config = dict(config or {})
        get_scenario(self.name.lower(), **config)  # a bad override fails here, in one line
        return SvmixTaskClass(name=self.name, config=config)


#: one task per benchmark name of the registry (its latest version), read from the registry
#: so that a new benchmark is a task without an edit here
SvmixTask = _SvmixTasks("SvmixTask", {name.upper(): None for name in benchmark_names()
                                      if "-" not in name})
SvmixTask.__doc__ = _SvmixTasks.__doc__

