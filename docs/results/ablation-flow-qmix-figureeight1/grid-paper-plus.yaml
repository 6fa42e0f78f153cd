# The other direction of the ablation on the Flow-faithful figureeight1, QMIX, 300 episodes,
# seeds 0-2: `paper` with one `tuned` ingredient switched on (parameter sharing is in
# grid.yaml; the SGNN shift, which QMIX lacks, in grid-sgnn-shift.yaml). The pure presets are
# the main experiment's QMIX runs (same seeds, same protocol).
episodes: 300
scenarios: [figureeight1]
algos: [qmix]
seeds: [0, 1, 2]
fixed: {no_progress: true}
grids:
  - {set: {preset: [paper], per_agent_ratio: ["on"]}}
  - {set: {preset: [paper], minibatches: [4]}}
  - {set: {preset: [paper], value_norm: ["on"]}}
  - {set: {preset: [paper], advantage: ["gae"]}}
  - {set: {preset: [paper], action_dist: ["tanh"]}}
  - {set: {preset: [paper], normalize_advantages: ["on"]}}
