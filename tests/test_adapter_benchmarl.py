"""The BenchMARL tasks (svmix[benchmarl]): BenchMARL's own runner, two iterations."""

from __future__ import annotations

import json
import math

import pytest

try:  # also skip where BenchMARL is installed but cannot import (1.5.1 with TorchRL 0.14)
    import benchmarl.experiment  # noqa: F401
except ImportError as exc:
    pytest.skip(f"BenchMARL unavailable ({exc}): pip install 'svmix[benchmarl]'",
                allow_module_level=True)

import torch  # noqa: E402
from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

import svmix  # noqa: E402
from svmix.adapters.benchmarl import SvmixTask  # noqa: E402


def _config(folder) -> ExperimentConfig:
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = 2
    cfg.on_policy_collected_frames_per_batch = 200
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 100
    cfg.evaluation_interval = 200
    cfg.evaluation_episodes = 2
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = True
    cfg.save_folder = str(folder)
    return cfg


@pytest.mark.parametrize("task,algo", [(SvmixTask.MERGE1, MappoConfig),
                                       (SvmixTask.FIGUREEIGHT1, IppoConfig)])
def test_experiment_runs_two_iterations(tmp_path, task, algo):
    torch.set_num_threads(1)
    H = 50
    exp = Experiment(task=task.get_task({"horizon_steps": H}),
                     algorithm_config=algo.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
                     critic_model_config=MlpConfig.get_from_yaml(), seed=0,
                     config=_config(tmp_path))
    assert exp.group_map == {"agents": [f"agent_{i}" for i in
                                        range(svmix.get_scenario(task.name.lower()).num_agents)]}
    exp.run()
    assert exp.n_iters_performed == 2 and exp.total_frames == 400
    results = list(tmp_path.glob("*/*.json"))
    assert len(results) == 1
    data = json.loads(results[0].read_text())
    # BenchMARL's json: environment -> task -> algorithm -> seed -> evaluation steps
    run = data["svmix"][task.name.lower()][algo.associated_class().__name__.lower()]["seed_0"]
    returns = [v["return"][0] for k, v in run.items() if k.startswith("step_")]
    assert returns and all(r == r for r in returns)  # evaluated, no NaN
    # the task's log_info: U of the episodes each collected batch ended (H = 50 steps, 100
    # frames per env per batch: two per env per iteration)
    rows = next(tmp_path.glob("*/*/scalars/episode_utility.csv")).read_text().split()
    assert len(rows) == 2
    assert all(math.isfinite(float(r.split(",")[1])) for r in rows)


def test_bad_override_and_discrete_actions_raise():
    with pytest.raises(ValueError, match="horizon_steps"):
        SvmixTask.MERGE1.get_task({"horizon_steps": -1})
    with pytest.raises(ValueError, match="continuous actions"):
        SvmixTask.MERGE1.get_task().get_env_fun(1, False, 0, "cpu")


def test_tasks_are_the_presets():
    """One task per benchmark of Flow's table (the latest versions); the queue variants
    (`merge1-queue`, ...) have no task: a BenchMARL task name is an identifier."""
    assert {t.name.lower() for t in SvmixTask} == {n for n in svmix.PRESETS if "-" not in n}
