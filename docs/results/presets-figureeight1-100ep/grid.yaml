# paper vs tuned for SVMIX, FIRL and MGAN on figureeight1 (current dynamics), 100 episodes,
# seeds 0-1, seed 0 first (QMIX's cells are in ../ablation-qmix-figureeight1), plus the IDM
# baseline. Cells run in this order; the sweep resumes where it was stopped.
episodes: 100
scenarios: [figureeight1]
fixed: {no_progress: true}
grids:
  - {algos: [idm], seeds: [0]}
  - {algos: [svmix, firl, mgan], seeds: [0], set: {preset: [paper, tuned]}}
  - {algos: [svmix, firl, mgan], seeds: [1], set: {preset: [paper, tuned]}}
