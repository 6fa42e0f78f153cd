# The other direction of the ablation on the Flow-faithful figureeight1, 300 episodes, seeds
# 0-2: `paper` with one `tuned` ingredient switched on (QMIX; parameter sharing is in
# grid.yaml), and the SGNN ingredient, which only SVMIX has, both ways: `paper` with the
# normalised shift and `tuned` without it. The pure presets are the main experiment's
# QMIX and SVMIX runs (same seeds, same protocol).
episodes: 300
scenarios: [figureeight1]
seeds: [0, 1, 2]
fixed: {no_progress: true}
grids:
  - {algos: [qmix], set: {preset: [paper], per_agent_ratio: ["on"]}}
  - {algos: [qmix], set: {preset: [paper], minibatches: [4]}}
  - {algos: [svmix], set: {preset: [paper], normalise_shift: ["on"]}}
  - {algos: [qmix], set: {preset: [paper], value_norm: ["on"]}}
  - {algos: [qmix], set: {preset: [paper], advantage: ["gae"]}}
  - {algos: [qmix], set: {preset: [paper], normalize_advantages: ["on"]}}
  - {algos: [qmix], set: {preset: [paper], action_dist: ["tanh"]}}
  - {algos: [svmix], set: {preset: [tuned], normalise_shift: ["off"]}}
