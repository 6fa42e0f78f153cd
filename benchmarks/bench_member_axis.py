"""Two ways to run a learner's arithmetic over a member axis, side by side: the batched
products of ``svmix.algos.population.nets`` against ``torch.func`` (``stack_module_state``,
``functional_call``, ``vmap``), and, as the baseline, P solo modules in a Python loop.

One measurement is the core of a PPO step of P members: the actor's and the value path's
forward passes (critic, then the algorithm's mixer), a clipped policy loss and a squared
value loss, and the gradient of both with respect to every member's parameters. Inputs are
of the paper's update shape (N_batch = 256 rows of the scenario's obs, state and mask) and
are random, since only the arithmetic is timed. The solo SVMIX mixer cannot be vmapped as it
is written. Its SGNN draws the RES edges in place inside the forward, which vmap allows only
as one draw shared by every member (``randomness="same"``, used here), and it branches on the
data (it skips the pair masking when every agent is present), which vmap refuses; the
script says so for that algorithm. The batched products take each member's draws as inputs
and match its solo run to float rounding.

    python benchmarks/bench_member_axis.py --algos svmix,qmix,mgan --sizes 1,4,10 --rounds 5

Prints, per scenario, algorithm and size, the median time per step of each way and the
ratios to the batched products (above 1: slower than them).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from torch.func import functional_call, grad, stack_module_state, vmap

from svmix.algos.population import PopulationLearner
from svmix.algos.presets import resolve
from svmix.experiments.population import build_member
from svmix.experiments.protocol import ProtocolConfig


def _build(scenario: str, algo: str, preset: str, size: int):
    built = [build_member(ProtocolConfig(scenario=scenario, algo=algo, seed=s),
                          resolve(preset, algo)) for s in range(size)]
    solos, gens = [b[2] for b in built], [b[3] for b in built]
    env = built[0][0]
    return solos, gens, env


def _inputs(env, size: int, rows: int, gen: torch.Generator) -> dict[str, torch.Tensor]:
    n, d = env.num_agents, env.obs_dim
    s = env.state_dim
    return {
        "obs": torch.randn(size, rows, n, d, generator=gen),
        "state": torch.randn(size, rows, s, generator=gen),
        "mask": torch.ones(size, rows, n, dtype=torch.bool),
        "actions": torch.randn(size, rows, n, generator=gen),
        "old_logp": torch.randn(size, rows, n, generator=gen) - 1.0,
        "adv": torch.randn(size, rows, generator=gen),
        "target": torch.randn(size, rows, generator=gen),
    }


def _loss(mean, std, v_tot, actor, x, clip: float = 0.2) -> torch.Tensor:
    """The PPO step's two losses summed (joint ratio over the agents, as the paper's)."""
    logp = actor.log_prob_from(mean, std, x["actions"])
    ratio = (logp - x["old_logp"]).sum(-1).exp()
    adv = x["adv"]
    pi = -torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean(-1)
    v = (0.5 * (x["target"] - v_tot).pow(2)).mean(-1)
    return (pi + v).sum()


def _norms(grads_per_member: list[list[torch.Tensor]]) -> torch.Tensor:
    """(P,) the L2 norm of each member's whole gradient: what the three ways must agree on."""
    return torch.stack([torch.sqrt(sum(g.pow(2).sum() for g in gs)) for gs in grads_per_member])


def batched_step(L: PopulationLearner, x) -> list[torch.Tensor]:
    ids = torch.arange(L.size)
    theta_a = [t.detach().requires_grad_(True) for t in L.actor.select(ids)]
    theta_v = [t.detach().requires_grad_(True) for t in L.value.select(ids)]
    rows = [x["obs"].shape[1]] * L.size
    v_tot = L.v_tot(theta_v, ids, x["obs"], x["state"], x["mask"], rows)
    mean, std = L.policy(theta_a, x["obs"])
    loss = _loss(mean, std, v_tot, L.actor_t, x)
    grads = torch.autograd.grad(loss, [*theta_a, *theta_v])
    return [[g[k] for g in grads] for k in range(L.size)]


class VmapStep:
    """The same step as one function of one member's parameters, vmapped over members."""

    def __init__(self, solos) -> None:
        first = solos[0]
        self.actor, self.critic = first.actor, first.critic
        self.mixer = getattr(first, "mixer", None)
        self.pa, _ = stack_module_state([s.actor for s in solos])
        self.pc, _ = stack_module_state([s.critic for s in solos])
        self.pm = stack_module_state([s.mixer for s in solos])[0] if self.mixer else None
        actor, critic, mixer = self.actor, self.critic, self.mixer

        def one(pa, pc, pm, x):
            mean, std = functional_call(actor, pa, (x["obs"],))
            values = functional_call(critic, pc, (x["obs"],))
            v_tot = functional_call(mixer, pm, (values, x["state"], x["mask"], x["obs"]))
            return _loss(mean, std, v_tot, actor, x)

        self.fn = vmap(grad(one, argnums=(0, 1, 2)), randomness="same")

    def __call__(self, x) -> list[list[torch.Tensor]]:
        ga, gc, gm = self.fn(self.pa, self.pc, self.pm, x)
        flat = [*ga.values(), *gc.values(), *gm.values()]
        return [[g[k] for g in flat] for k in range(flat[0].shape[0])]


def loop_step(solos, x) -> list[list[torch.Tensor]]:
    """P solo modules one after the other (no member axis at all)."""
    out = []
    for k, s in enumerate(solos):
        xk = {n: t[k] for n, t in x.items()}
        mean, std = s.actor(xk["obs"])
        v_tot = s.mixer(s.critic(xk["obs"]), xk["state"], xk["mask"], obs=xk["obs"])
        one = {n: t.unsqueeze(0) for n, t in xk.items()}
        loss = _loss(mean.unsqueeze(0), std.unsqueeze(0), v_tot.unsqueeze(0), s.actor, one)
        params = [*s.actor.parameters(), *s.critic.parameters(), *s.mixer.parameters()]
        grads = torch.autograd.grad(loss, params, allow_unused=True)
        out.append([g for g in grads if g is not None])
    return out


def _time(fn, reps: int) -> float:
    fn()  # warm-up
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t) / reps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--algos", default="svmix,qmix,mgan")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--sizes", default="1,4,10")
    ap.add_argument("--rows", type=int, default=256, help="rows per step (the paper's N_batch)")
    ap.add_argument("--reps", type=int, default=5, help="steps per timing")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median)")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = []
    for scenario in args.scenarios.split(","):
        for algo in args.algos.split(","):
            for size in (int(s) for s in args.sizes.split(",")):
                solos, gens, env = _build(scenario, algo, args.preset, size)
                L = PopulationLearner(solos, gens)
                x = _inputs(env, size, args.rows, torch.Generator().manual_seed(0))
                vm = VmapStep(solos)
                ways = {"batched": lambda: batched_step(L, x), "vmap": lambda: vm(x),
                        "loop": lambda: loop_step(solos, x)}
                try:
                    vm(x)
                except RuntimeError as e:  # vmap refuses the module (see the docstring)
                    print(f"{scenario:13s} {algo:6s} P={size:<3d} vmap: not runnable "
                          f"({str(e).splitlines()[0][:90]})", flush=True)
                    del ways["vmap"]
                times: dict[str, list[float]] = {k: [] for k in ways}
                for _ in range(args.rounds):
                    for k, fn in ways.items():
                        times[k].append(_time(fn, args.reps))
                med = {k: statistics.median(v) for k, v in times.items()}
                row = {"scenario": scenario, "algo": algo, "size": size,
                       **{f"{k}_ms": 1e3 * v for k, v in med.items()},
                       **{f"{k}_over_batched": v / med["batched"] for k, v in med.items()
                          if k != "batched"}}
                out.append(row)
                cells = [f"{k} {1e3 * v:7.1f} ms" + ("" if k == "batched" else
                         f" ({v / med['batched']:.2f}x)") for k, v in med.items()]
                print(f"{scenario:13s} {algo:6s} P={size:<3d} " + "  ".join(cells), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
