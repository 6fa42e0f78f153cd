# Ablation of the tuned preset on the Flow-faithful figureeight1: QMIX, 300 episodes,
# seeds 0-2. Each cell is `tuned` with one ingredient switched back to the paper's value,
# plus `paper` with parameter sharing (the one ingredient the earlier reduced ablation
# found decisive). The pure presets are the main experiment's QMIX runs (same seeds, same
# protocol). normalise_shift is left out: it acts on the SGNN only, which QMIX lacks.
episodes: 300
scenarios: [figureeight1]
algos: [qmix]
seeds: [0, 1, 2]
fixed: {no_progress: true}
grids:
  - {set: {preset: [tuned], share_parameters: ["off"]}}
  - {set: {preset: [tuned], minibatches: [1]}}
  - {set: {preset: [tuned], advantage: ["nstep"]}}
  - {set: {preset: [tuned], value_norm: ["off"]}}
  - {set: {preset: [tuned], normalize_advantages: ["off"]}}
  - {set: {preset: [tuned], per_agent_ratio: ["off"]}}
  - {set: {preset: [tuned], action_dist: ["gaussian"]}}
  - {set: {preset: [paper], share_parameters: ["on"]}}
