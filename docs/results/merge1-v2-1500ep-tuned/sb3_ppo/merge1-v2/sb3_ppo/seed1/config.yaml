protocol:
  scenario: merge1-v2
  algo: sb3_ppo
  seed: 1
  episodes: 1500
  num_envs: 1
  eval_every: 10
  test_episodes: 5
  horizon: null
  backend: native
  scenario_overrides: {}
learner:
  algo: sb3_ppo
  preset: sb3-defaults
  library: stable-baselines3 2.9.2
  policy: MlpPolicy, one set of parameters for every RL vehicle
  learning_rate: 0.0003
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  clip_range: 0.2
scenario:
  id: merge1-v2
env:
  num_agents: 13
  obs_dim: 9
  horizon: 750
provenance:
  svmix_version: 0.1.0
  git_commit: 9ea7754b06a825e5e8d260f43ba2f65566b2563d
  git_dirty: false
  python: 3.11.7
  torch: 2.13.0+cpu
  numpy: 2.4.6
  numba: 0.68.1
  sumo: null
  libsumo: null
  command: svmix sb3_protocol.py --scenario merge1-v2 --seeds 1 --episodes 1500 --runs-dir
    RUNS/merge1-v2-ext
  started_utc: '2026-12-25T12:14:32+00:00'
  host_cpus: 2
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
