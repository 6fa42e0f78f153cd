# Reduced ablation of the tuned preset's ingredients: QMIX on figureeight1 (current
# dynamics), 100 episodes, seeds 0-1 (the tuned-minus-one cells run seed 0 first, then seed 1). normalise_shift is left out: it acts on the SGNN
# only, which QMIX does not have. The pure presets of seed 0 are the first 100 episodes
# of the 300-episode timing runs (same seed, same code: identical to a 100-episode run).
episodes: 100
scenarios: [figureeight1]
algos: [qmix]
seeds: [0, 1]
fixed: {no_progress: true}
grids:
  - {seeds: [1], set: {preset: [paper, tuned]}}
  - {set: {preset: [paper], share_parameters: ["on"]}}
  - {set: {preset: [paper], minibatches: [4]}}
  - {set: {preset: [paper], advantage: ["gae"]}}
  - {set: {preset: [paper], value_norm: ["on"]}}
  - {set: {preset: [paper], normalize_advantages: ["on"]}}
  - {set: {preset: [paper], per_agent_ratio: ["on"]}}
  - {set: {preset: [paper], action_dist: ["tanh"]}}
  - {seeds: [0], set: {preset: [tuned], share_parameters: ["off"]}}
  - {seeds: [0], set: {preset: [tuned], minibatches: [1]}}
  - {seeds: [0], set: {preset: [tuned], advantage: ["nstep"]}}
  - {seeds: [0], set: {preset: [tuned], value_norm: ["off"]}}
  - {seeds: [0], set: {preset: [tuned], normalize_advantages: ["off"]}}
  - {seeds: [0], set: {preset: [tuned], per_agent_ratio: ["off"]}}
  - {seeds: [0], set: {preset: [tuned], action_dist: ["gaussian"]}}
  - {seeds: [1], set: {preset: [tuned], share_parameters: ["off"]}}
  - {seeds: [1], set: {preset: [tuned], minibatches: [1]}}
  - {seeds: [1], set: {preset: [tuned], advantage: ["nstep"]}}
  - {seeds: [1], set: {preset: [tuned], value_norm: ["off"]}}
  - {seeds: [1], set: {preset: [tuned], normalize_advantages: ["off"]}}
  - {seeds: [1], set: {preset: [tuned], per_agent_ratio: ["off"]}}
  - {seeds: [1], set: {preset: [tuned], action_dist: ["gaussian"]}}
