"""The configuration of the PPO learners (VDPPOConfig): every hyperparameter of the
value-decomposition learners and of the baselines built on them, with its validation, and
which of the two update paths a config takes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["VD_ALGOS", "ADVANTAGES", "ACTION_DISTS", "VDPPOConfig", "uses_paper_update"]

#: --algo choices served by this learner (all are mixer registry names).
VD_ALGOS = ("svmix", "qmix", "vdn", "mgan")
ADVANTAGES = ("nstep", "gae")
ACTION_DISTS = ("gaussian", "tanh")


@dataclass(frozen=True)
class VDPPOConfig:
    """Hyperparameters of the value-decomposition PPO learner.

    Paper values (SPEC 3): gamma, clip_eps, num_filters F, order K, keep_prob p. SPEC's
    suggestions: batch_size N_batch = 256, epochs N_epoch = 4 (N_epoch * N_batch = 1024),
    embed_dim C = 32. Everything else is our choice (the paper is silent), picked as common
    PPO defaults: (64, 64) tanh MLPs, Adam with lr 3e-4 (actor) / 1e-3 (value path), global
    gradient-norm clip 0.5, initial sigma = exp(log_std_init) = 1 m/s^2, no entropy bonus and
    no advantage normalisation (the paper's loss, eq. (10), has neither).

    These defaults were kept after a short sweep on figureeight1 (40 training episodes, seeds
    0 and 1, seed 2 too for the two front runners; test U = mean of the 5 test episodes, "c" =
    collided test episodes of 5; one thread each, two runs at a time):

    ============================  ===================  ===================  ==============
    change from the defaults      U@30 (s0 / s1 / s2)  U@40 (s0 / s1 / s2)  c@30+40 (/10)
    ============================  ===================  ===================  ==============
    none (defaults)               .066 / .045 / .094   .081 / .093 / .096   0 / 0 / 0
    lr_actor 1e-3                 .062 / .039          .070 / .086          0 / 0
    lr_actor 3e-3                 .054 / .055          .092 / .020          0 / 0
    max_grad_norm 5               .053 / .045          .059 / .062          0 / 0
    normalize_advantages          .077 / .084 / .107   .130 / .093 / .048   1 / 3 / 0
    norm_adv + lr_actor 1e-3      .044 / .033          .038 / .096          0 / 0
    norm_adv + log_std_init -.69  .019 / .048          .102 / .048          5 / 0
    log_std_init -0.69 (sigma .5) .073 / .071          .066 / .044          0 / 0
    ============================  ===================  ===================  ==============

    A larger actor lr does move the policy (approx-KL 2e-4 -> 7e-3, clip fraction 0 -> 0.08
    at 1e-3; 0.12-0.25 and unstable at 3e-3) but does not raise U by episode 40; a looser
    gradient clip is worse (Adam is insensitive to the gradient's scale, the clip mostly caps
    outliers). Advantage normalisation is the only change with a higher mean U at 30-40, but
    with more collisions (4 of 30 test episodes at 30/40, 5 of 5 at episode 50 for seed 2,
    19 vs 5 training-episode collisions in 3 x 40) and no clear margin at 2-3 seeds; extended
    to 60 episodes it falls behind (U@60 .056 / .009 / .139 with 5 collisions, defaults .081 /
    .125 / .087 with none), so it stays an option, not the default.

    At the full 300 episodes (2026-12-13, seeds 0-3, mean test U over the evaluations at
    210-300 episodes / share of collided test episodes there): defaults .071 / .315 / .121 /
    .092 (mean .150, collided 24 %); normalize_advantages .270 / .206 / .069 / .126 (mean .168,
    collided 36 %); per_agent_ratio on seeds 0 and 1 ended at .226 and .004 (defaults .042 and
    .362). No setting beats the seed-to-seed spread, so the defaults stay the paper's.
    """

    algo: str = "svmix"  #: mixer name: svmix | qmix | vdn | mgan
    gamma: float = 0.99
    clip_eps: float = 0.2
    batch_size: int = 256  #: N_batch, time steps per segment (of all B envs)
    epochs: int = 4  #: N_epoch, full-batch epochs per segment
    lr_actor: float = 3e-4
    lr_value: float = 1e-3  #: critics + SGNN + VMIX (one optimiser)
    max_grad_norm: float = 0.5  #: per optimiser, global L2 norm
    hidden: tuple[int, ...] = (64, 64)  #: actor and critic hidden widths
    share_parameters: bool = False  #: one actor/critic for all agents (paper: separate)
    log_std_init: float = 0.0
    state_dependent_std: bool = True  #: sigma_i(o_i) from the actor MLP, as in the paper
    entropy_coef: float = 0.0
    normalize_advantages: bool = False  #: actor sees (A - mean) / std; not the paper's
    per_agent_ratio: bool = False  #: one ratio per agent instead of the joint ratio
    bootstrap_truncation: bool = False  #: horizon is not terminal: bootstrap V_tot(final obs)
    # SGNN (svmix only)
    num_filters: int = 32  #: F
    order: int = 3  #: K
    keep_prob: float = 0.7  #: p, RES edge keep probability
    shift: str = "adjacency"  #: S_k = A_k + I ("adjacency") or L_k ("laplacian")
    normalise_shift: bool = False
    readout_hidden: int = 64
    # VMIX (svmix, qmix)
    embed_dim: int = 32  #: C
    hypernet_hidden: int = 64
    # MGAN
    mgan_heads: int = 4
    mgan_width: int = 32
    # Ingredients of the `tuned` preset (svmix/algos/presets.py), each switchable on its own;
    # every default is the paper's learner (SPEC 3). share_parameters, normalize_advantages,
    # per_agent_ratio and normalise_shift above are ingredients too.
    agent_id_input: bool = False  #: append the slot one-hot to actor and critic inputs
    minibatches: int = 1  #: minibatches per epoch over the segment (1: full-batch steps)
    advantage: str = "nstep"  #: "nstep" (SPEC 3's segment return minus V) or "gae"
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
        if not self.action_low < self.action_high:
            raise ValueError(f"action_low={self.action_low!r} must be below action_high="
                             f"{self.action_high!r}")
        # YAML round trips give lists; keep the dataclass hashable and comparable.
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @classmethod
    def from_dict(cls, d: dict) -> "VDPPOConfig":
        """Build from a dict, ignoring unknown keys (so a run's config.yaml can be fed back)."""
        names = {f.name for f in dataclasses.fields(cls)}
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
