"""The paper's hyperparameters, written once (its Table of simulation parameters): the
defaults of the learner config, of the SGNN and mixer modules and of the report's SGNN study.
Nothing here imports anything, so the command-line parser can read them without torch."""

#: F, the SGNN's graph filters
NUM_FILTERS = 32
#: K, the order of each graph filter
ORDER = 3
#: p, the probability of keeping each edge of the random edge sampling (RES)
KEEP_PROB = 0.7
#: C, the mixing network's embedding width
EMBED_DIM = 32
#: tau, FIRL's updates between consensus rounds
TAU = 10
#: the discount factor gamma
GAMMA = 0.99
#: PPO's clip epsilon
CLIP_EPS = 0.2
#: N_batch, time steps per segment
BATCH_SIZE = 256
#: N_epoch, full-batch epochs per segment
EPOCHS = 4
