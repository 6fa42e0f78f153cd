"""The configuration of the PPO learners (VDPPOConfig): every hyperparameter of the
value-decomposition learners and of the baselines built on them, with its validation, and
which of the two update paths a config takes."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .. import paper

__all__ = ["VD_ALGOS", "ADVANTAGES", "ACTION_DISTS", "VDPPOConfig", "uses_paper_update"]

#: --algo choices served by this learner (all are mixer registry names).
VD_ALGOS = ("svmix", "qmix", "vdn", "mgan")
ADVANTAGES = ("nstep", "gae")
ACTION_DISTS = ("gaussian", "tanh")


@dataclass(frozen=True)
class VDPPOConfig:
    """Hyperparameters of the value-decomposition PPO learner.

    The paper's values: gamma, clip_eps, num_filters F, order K, keep_prob p; N_batch = 256,
    N_epoch = 4 (N_epoch * N_batch = 1024) and embed_dim C = 32 as the paper's setup suggests.
    Everything else the paper leaves open and is a common PPO default: (64, 64) tanh MLPs,
    Adam with lr 3e-4 (actor) / 1e-3 (value path), global gradient-norm clip 0.5, initial
    sigma = exp(log_std_init) = 1 m/s^2, no entropy bonus and no advantage normalisation (the
    paper's loss, eq. (10), has neither). A short sweep of learning rates, clip, advantage
    normalisation and the initial sigma found no setting beyond the seed-to-seed spread, so
    the defaults stay the paper's (CHANGELOG.md); the ``tuned`` preset (presets.py) is where
    the field's other ingredients live.
    """

    algo: str = "svmix"  #: mixer name: svmix | qmix | vdn | mgan
    gamma: float = paper.GAMMA
    clip_eps: float = paper.CLIP_EPS
    batch_size: int = paper.BATCH_SIZE  #: N_batch, time steps per segment (of all B envs)
    epochs: int = paper.EPOCHS  #: N_epoch, full-batch epochs per segment
    lr_actor: float = 3e-4
    lr_value: float = 1e-3  #: critics + SGNN + VMIX (one optimiser)
    max_grad_norm: float = 0.5  #: per optimiser, global L2 norm
    hidden: tuple[int, ...] = (64, 64)  #: actor and critic hidden widths
    share_parameters: bool = False  #: one actor/critic for all agents (paper: separate)
    log_std_init: float = 0.0
    state_dependent_std: bool = True  #: sigma_i(o_i) from the actor MLP, as in the paper
    entropy_coef: float = 0.0
    normalise_advantages: bool = False  #: actor sees (A - mean) / std; not the paper's
    per_agent_ratio: bool = False  #: one ratio per agent instead of the joint ratio
    bootstrap_truncation: bool = False  #: horizon is not terminal: bootstrap V_tot(final obs)
    #: training only: subtracted from the reward of a collision's step in the segments the
    #: learner updates on (the env's reward there is 0, Flow's); what runs report is Flow's
    collision_penalty: float = 0.0
    # SGNN (svmix only)
    num_filters: int = paper.NUM_FILTERS  #: F
    order: int = paper.ORDER  #: K
    keep_prob: float = paper.KEEP_PROB  #: p, RES edge keep probability
    shift: str = "adjacency"  #: S_k = A_k + I ("adjacency") or L_k ("laplacian")
    normalise_shift: bool = False
    readout_hidden: int = 64
    # VMIX (svmix, qmix)
    embed_dim: int = paper.EMBED_DIM  #: C
    hypernet_hidden: int = 64
    # MGAN
    mgan_heads: int = 4
    mgan_width: int = 32
    # Ingredients of the `tuned` preset (svmix/algos/presets.py), each switchable on its own;
    # every default is the paper's learner. share_parameters, normalise_advantages,
    # per_agent_ratio and normalise_shift above are ingredients too.
    agent_id_input: bool = False  #: append the slot one-hot to actor and critic inputs
    minibatches: int = 1  #: minibatches per epoch over the segment (1: full-batch steps)
    advantage: str = "nstep"  #: "nstep" (the paper's segment return minus V) or "gae"
    gae_lambda: float = 0.95  #: GAE lambda (advantage="gae" only)
    value_norm: bool = False  #: the value path predicts ValueNorm-normalised targets
    action_dist: str = "gaussian"  #: "gaussian" (the env clips) or "tanh" (squashed, in bounds)
    action_low: float = -3.0  #: executed-action bounds for action_dist="tanh" (the scenarios'
    action_high: float = 3.0  #: rl_accel_min/max_mps2; protocol.train takes them from the env)

    def __post_init__(self) -> None:
        if self.algo not in VD_ALGOS:
            raise ValueError(f"algo={self.algo!r} is invalid: must be one of {VD_ALGOS}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma={self.gamma!r} is invalid: must be in [0, 1]")
        if not self.clip_eps > 0:
            raise ValueError(f"clip_eps={self.clip_eps!r} is invalid: must be > 0")
        for name in ("batch_size", "epochs", "num_filters", "embed_dim", "mgan_heads", "mgan_width"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be >= 1")
        if self.order < 0:
            raise ValueError(f"order={self.order!r} is invalid: must be >= 0")
        if not 0.0 <= self.keep_prob <= 1.0:
            raise ValueError(f"keep_prob={self.keep_prob!r} is invalid: must be in [0, 1]")
        for name in ("lr_actor", "lr_value", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be > 0")
        if not isinstance(self.minibatches, int) or self.minibatches < 1:
            raise ValueError(f"minibatches={self.minibatches!r} is invalid: must be an integer >= 1")
        if self.advantage not in ADVANTAGES:
            raise ValueError(f"advantage={self.advantage!r} is invalid: must be one of {ADVANTAGES}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda={self.gae_lambda!r} is invalid: must be in [0, 1]")
        if self.action_dist not in ACTION_DISTS:
            raise ValueError(f"action_dist={self.action_dist!r} is invalid: must be one of "
                             f"{ACTION_DISTS}")
        if not (math.isfinite(self.collision_penalty) and self.collision_penalty >= 0):
            raise ValueError(f"collision_penalty={self.collision_penalty!r} is invalid: must be "
                             "a finite number >= 0")
        if not self.action_low < self.action_high:
            raise ValueError(f"action_low={self.action_low!r} must be below action_high="
                             f"{self.action_high!r}")
        # YAML round trips give lists; keep the dataclass hashable and comparable.
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @classmethod
    def from_dict(cls, d: dict) -> "VDPPOConfig":
        """Build from a dict, ignoring unknown keys (so a run's config.yaml can be fed back);
        a field's earlier name (RENAMED_FIELDS) is read as the field, so that an old run's
        setting is not dropped on resume."""
        names = {f.name for f in dataclasses.fields(cls)}
        d = {RENAMED_FIELDS.get(k, k): v for k, v in d.items()}
        return cls(**{k: v for k, v in d.items() if k in names})

    def mixer_kwargs(self) -> dict:
        if self.algo == "svmix":
            return dict(num_filters=self.num_filters, order=self.order, keep_prob=self.keep_prob,
                        shift=self.shift, normalise=self.normalise_shift,
                        readout_hidden=self.readout_hidden, embed_dim=self.embed_dim,
                        hypernet_hidden=self.hypernet_hidden)
        if self.algo == "qmix":
            return dict(embed_dim=self.embed_dim, hypernet_hidden=self.hypernet_hidden)
        if self.algo == "mgan":
            return dict(num_heads=self.mgan_heads, width=self.mgan_width,
                        hypernet_hidden=self.hypernet_hidden)
        return {}


def uses_paper_update(c: VDPPOConfig) -> bool:
    """The paper's update (N_epoch full-batch epochs, the value loss on the same forward pass
    as the targets) serves every config without minibatches, GAE or value normalisation;
    the others take the minibatch update."""
    return c.minibatches == 1 and c.advantage == "nstep" and not c.value_norm


#: earlier field name -> its name now (config.yaml files written before the rename)
RENAMED_FIELDS = {"normalize_advantages": "normalise_advantages"}

#: FIRL's consensus graphs: v2v (G_t), ring, complete (FedAvg)
FIRL_GRAPHS = ("v2v", "ring", "complete")


@dataclass(frozen=True)
class LearnerFields(VDPPOConfig):
    """Every learner's config fields (the VD ones keep their meaning), without the checks
    that need the algorithm registry: svmix.algos.registry.LearnerConfig adds those. Torch-free,
    so that the command line's flags and their defaults are read from here."""

    tau: int = paper.TAU  #: FIRL: updates between consensus rounds
    firl_graph: str = "v2v"  #: FIRL: consensus graph, one of FIRL_GRAPHS
    #: the named preset these values were resolved from (svmix/algos/presets.py); a flag
    #: that overrides a value leaves the name and the override shows in the config
    preset: str = "paper"
