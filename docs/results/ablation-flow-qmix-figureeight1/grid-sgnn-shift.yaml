# The SGNN ingredient of the ablation (Flow-faithful figureeight1, SVMIX, 300 episodes,
# seeds 0-2): the normalised SGNN shift switched on under `paper` and off under `tuned`.
# The pure presets are the main experiment's SVMIX runs (same seeds, same protocol).
episodes: 300
scenarios: [figureeight1]
algos: [svmix]
seeds: [0, 1, 2]
fixed: {no_progress: true}
grids:
  - {set: {preset: [paper], normalise_shift: ["on"]}}
  - {set: {preset: [tuned], normalise_shift: ["off"]}}
