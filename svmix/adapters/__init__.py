"""Adapters from svmix's batched VecEnv to the training libraries of the field.

Each lives in its own module behind an extra, imported only when used:
`svmix.adapters.sb3` (svmix[sb3]), `svmix.adapters.torchrl` (svmix[torchrl]),
`svmix.adapters.benchmarl` (svmix[benchmarl]). They wrap the fast VecEnv, not the PettingZoo
env, and add nothing to the MDP.
"""
