"""A population of PPO learners of one shape, trained together.

:class:`PopulationLearner` takes S solo learners (each built with its own seed exactly as
``svmix train --seed k`` builds it) and trains them as one: their parameters are rows of one
(S, *shape) tensor per parameter, every forward pass and gradient covers all members at once
(:mod:`.nets`), and each member keeps its own random generator, learning rates, gradient
clip, Adam moments and ValueNorm statistics. Nothing is shared between members; the member
axis only batches the arithmetic.

The update math is the solo learners' (:mod:`svmix.algos.vd_ppo`, :mod:`svmix.algos.ippo`),
written over the member axis in :mod:`.updates`. The solo modules stay the members' home:
checkpoints are written and read through them, in the solo format, so a member's run folder
is an ordinary run (``eval``, ``report`` and solo ``--resume`` read it as any other).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from ..firl import FIRL
from ..ippo import IndependentPPO
from ..vd_ppo import PPOLearnerBase
from . import nets
from .flat import Stacked, StackedAdam
from .stats import PopValueNorm

__all__ = ["PER_MEMBER_FIELDS", "shape_key", "PopulationLearner"]

#: learner fields that may differ between the members of one population (each member gets
#: its own value); every other field fixes shapes or the update's control flow and must agree
PER_MEMBER_FIELDS = ("lr_actor", "lr_value", "max_grad_norm", "clip_eps", "entropy_coef",
                     "keep_prob")


def shape_key(config) -> tuple:
    """What members of one population must share: every field but PER_MEMBER_FIELDS."""
    d = dataclasses.asdict(config)
    return tuple(sorted((k, str(v)) for k, v in d.items() if k not in PER_MEMBER_FIELDS))


class PopulationLearner:
    """S solo learners of one shape, as one batched learner.

    Args:
        solos: the members' solo learners (VDPPO / MAPPO / IndependentPPO / FIRL), all with
            the same :func:`shape_key`.
        generators: one torch.Generator per member, in the state the member's solo run's
            global torch RNG is in after its learner was built.
    """

    def __init__(self, solos: list[PPOLearnerBase], generators: list[torch.Generator]) -> None:
        if not solos or len(solos) != len(generators):
            raise ValueError("a population needs one generator per member (and a member)")
        keys = {shape_key(s.config) for s in solos}
        if len(keys) != 1 or len({type(s) for s in solos}) != 1:
            raise ValueError("members of one population must share their shapes: every "
                             f"learner setting but {PER_MEMBER_FIELDS} must agree")
        first = solos[0]
        self.solos, self.generators = solos, generators
        self.size = len(solos)
        self.config = first.config
        self.independent = isinstance(first, IndependentPPO)
        self.firl = isinstance(first, FIRL)
        self.num_agents = first.num_agents
        self.actor_t, self.critic_t = first.actor, first.critic
        self.mixer_t = getattr(first, "mixer", None)
        self.actor = Stacked.of([list(s.actor.named_parameters()) for s in solos])
        self.value = Stacked.of([self._value_named(s) for s in solos])

        def col(name: str) -> torch.Tensor:
            return torch.tensor([float(getattr(s.config, name)) for s in solos])

        self.lr_actor, self.lr_value = col("lr_actor"), col("lr_value")
        self.max_grad_norm, self.clip_eps = col("max_grad_norm"), col("clip_eps")
        self.entropy_coef, self.keep_prob = col("entropy_coef"), col("keep_prob")
        self.actor_opt = StackedAdam(self.actor, self.lr_actor)
        self.value_opt = StackedAdam(self.value, self.lr_value)
        shape = (self.num_agents,) if self.independent else ()
        self.value_norm = PopValueNorm(self.size, shape) if self.config.value_norm else None
        self.sgnn = getattr(self.mixer_t, "sgnn", None)
        if self.size == 1:
            # A population of one acts through its solo actor module, whose parameters are
            # made views of the stacked rows (every write to those is in place, so the
            # module always holds the live parameters): acting once per env step, the
            # module's forward is cheaper than the member-axis one.
            with torch.no_grad():
                for prm, t in zip(first.actor.parameters(), self.actor.tensors):
                    prm.data = t[0]

    @staticmethod
    def _value_named(solo) -> list[tuple[str, torch.nn.Parameter]]:
        """The value path in the solo value optimiser's parameter order."""
        named = [(f"critic.{n}", p) for n, p in solo.critic.named_parameters()]
        if hasattr(solo, "mixer"):
            named += [(f"mixer.{n}", p) for n, p in solo.mixer.named_parameters()]
        return named

    # -- forward passes -----------------------------------------------------------------
    def value_views(self, theta: list[torch.Tensor]) -> tuple[dict, dict]:
        views = self.value.views(theta)
        critic = {k[len("critic."):]: v for k, v in views.items() if k.startswith("critic.")}
        mixer = {k[len("mixer."):]: v for k, v in views.items() if k.startswith("mixer.")}
        return critic, mixer

    def v_tot(self, theta_v: list[torch.Tensor], ids, obs, state, mask, rows: list[int] | None
              ) -> torch.Tensor:
        """V_tot (P, R) of members ``ids`` (the mixer over the critics); ``rows``: the row
        count each member's solo forward would cover (its RES draws), None for no draws."""
        pc, pm = self.value_views(theta_v)
        values = nets.critic_forward(pc, self.critic_t, obs)
        noise = None
        if self.sgnn is not None:
            gens = [self.generators[k] for k in ids.tolist()]
            noise = nets.draw_res_noise(gens, rows, self.sgnn.order, self.num_agents,
                                        self.sgnn.num_filters)
        return nets.mixer_forward(pm, self.mixer_t, values, state, mask, obs, noise,
                                  self.keep_prob[ids])

    def critic(self, theta_v: list[torch.Tensor], obs: torch.Tensor) -> torch.Tensor:
        pc, _ = self.value_views(theta_v)
        return nets.critic_forward(pc, self.critic_t, obs)

    def policy(self, theta_a: list[torch.Tensor], obs: torch.Tensor):
        return nets.actor_forward(self.actor.views(theta_a), self.actor_t, obs)

    # -- acting -------------------------------------------------------------------------
    def act(self, obs: np.ndarray, ids: list[int], deterministic: bool = False,
            draw: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """obs (len(ids), B, N, d) of members ``ids`` -> (samples, logp) (len(ids), B, N),
        each member's noise from its own generator (the draw its solo run makes).
        ``draw`` (len(ids),) bool: the members that act now; the others draw nothing (their
        rows are computed, since a batched pass over every member is no dearer than over a
        subset, and not to be used)."""
        with torch.inference_mode():
            o = torch.as_tensor(obs, dtype=torch.float32)
            if self.size == 1 and (draw is None or draw[0]):  # the solo actor, aliased
                if deterministic:
                    mean = self.actor_t.to_env(self.actor_t(o[0])[0]).unsqueeze(0)
                    return mean.numpy().astype(np.float64), np.zeros(mean.shape, np.float32)
                a, logp = self.actor_t.sample(o[0], generator=self.generators[0])
                return a.unsqueeze(0).numpy().astype(np.float64), logp.unsqueeze(0).numpy()
            theta = self.actor.tensors if self.actor.is_all(ids) else \
                self.actor.select(torch.as_tensor(ids))
            mean, std = self.policy(theta, o)
            if deterministic:
                mean = self.actor_t.to_env(mean)
                return mean.numpy().astype(np.float64), np.zeros(mean.shape, np.float32)
            if len(ids) == 1 and (draw is None or draw[0]):
                eps = torch.randn(mean.shape[1:], generator=self.generators[ids[0]],
                                  dtype=mean.dtype).unsqueeze(0)
            else:
                eps = torch.zeros(mean.shape)
                for j, k in enumerate(ids):
                    if draw is None or draw[j]:
                        eps[j] = torch.randn(mean.shape[1:], generator=self.generators[k],
                                             dtype=mean.dtype)
            a, logp = self.actor_t.sample_with(mean, std, eps)
            return a.numpy().astype(np.float64), logp.numpy()

    def env_actions(self, samples: np.ndarray) -> np.ndarray:
        if self.actor_t.squash is None:
            return samples
        with torch.inference_mode():
            return self.actor_t.to_env(torch.as_tensor(samples)).numpy()

    # -- learning -----------------------------------------------------------------------
    def update(self, ids: list[int], segs: list) -> list[dict[str, float]]:
        """One update of each member in ``ids`` on its own segment (all of one length T and
        width B); returns each member's logs, as its solo learner's update returns them."""
        from .updates import update_population

        logs = update_population(self, torch.as_tensor(ids), segs)
        if self.firl:
            for k, seg, lg in zip(ids, segs, logs):
                solo = self.solos[k]
                solo.updates_done += 1
                if solo.updates_done % solo.tau == 0:
                    self._to_solo(k)
                    solo.consensus(getattr(seg, "graph", None))
                    self._from_solo(k)
                lg["consensus_rounds"] = float(solo.consensus_rounds)
        return logs

    def finite(self) -> torch.Tensor:
        """(S,) bool: members whose parameters are all finite."""
        return self.actor.finite() & self.value.finite()

    # -- the members' solo modules (checkpoints, evaluation, parameter counts) ----------
    @torch.no_grad()
    def _to_solo(self, k: int) -> None:
        solo = self.solos[k]
        for p, t in zip(solo.actor.parameters(), self.actor.member(k)):
            p.copy_(t)  # (a population of one's actor is a view of its row: the same values)
        for (_, p), t in zip(self._value_named(solo), self.value.member(k)):
            p.copy_(t)

    @torch.no_grad()
    def _from_solo(self, k: int) -> None:
        solo = self.solos[k]
        self.actor.set_member(k, list(solo.actor.parameters()))
        self.value.set_member(k, [p for _, p in self._value_named(solo)])

    def member(self, k: int) -> PPOLearnerBase:
        """Member k's solo learner, brought up to date (parameters, Adam moments,
        ValueNorm statistics): its checkpoint_state() is the solo run's format."""
        self._to_solo(k)
        solo = self.solos[k]
        for opt, stacked_opt in ((solo.actor_opt, self.actor_opt),
                                 (solo.value_opt, self.value_opt)):
            sd = opt.state_dict()
            sd["state"] = stacked_opt.member_state(k)
            opt.load_state_dict(sd)
        if self.value_norm is not None:
            self.value_norm.export(k, solo.value_normalizer)
        return solo

    def load_member(self, k: int, checkpoint_state: dict) -> None:
        """Member k from a solo checkpoint's ``policy`` entry."""
        solo = self.solos[k]
        solo.load_checkpoint_state(checkpoint_state)
        self._from_solo(k)
        self.actor_opt.load_member_state(k, solo.actor_opt.state_dict()["state"])
        self.value_opt.load_member_state(k, solo.value_opt.state_dict()["state"])
        if self.value_norm is not None:
            self.value_norm.load(k, solo.value_normalizer)
