"""Learner presets and their ingredients: sharing, the squashed policy, GAE, ValueNorm, FIRL
consensus over a graph, the minibatch update, the diagnostics and the CLI's --preset."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import torch
import yaml

from svmix.algos.consensus import (complete_graph, metropolis_hastings_weights, mix,
                                   ring_graph)
from svmix.algos.losses import discounted_returns, gae_advantages
from svmix.algos.presets import INGREDIENTS, PRESETS, preset_overrides, resolve
from svmix.algos.registry import LearnerConfig, build_learner, communication_overhead
from svmix.algos.vd_ppo import Segment, uses_paper_update
from svmix.cli import main
from svmix.nn.agents import AgentCritic, GaussianActor, with_agent_id
from svmix.nn.value_norm import ValueNorm

N, D, S = 4, 5, 6
ALGOS = ("svmix", "qmix", "mgan", "vdn", "mappo", "ippo", "firl")


def _segment(t=6, b=2, n=N, d=D, s=S, seed=0, graph=None):
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(t, b, n, dtype=torch.bool)
    return Segment(obs=torch.randn(t, b, n, d, generator=g),
                   state=torch.randn(t, b, s, generator=g), mask=mask,
                   actions=torch.randn(t, b, n, generator=g),
                   logp=-torch.rand(t, b, n, generator=g) - 1.0,
                   rewards=torch.randn(t, b, generator=g),
                   terminated=torch.zeros(t, b, dtype=torch.bool),
                   truncated=torch.zeros(t, b, dtype=torch.bool),
                   next_obs=torch.randn(t, b, n, d, generator=g),
                   next_state=torch.randn(t, b, s, generator=g), next_mask=mask.clone(),
                   graph=graph)


# -- presets resolve to the documented values ---------------------------------------------------

def test_paper_preset_is_the_learner_defaults_for_every_algo():
    for algo in ALGOS:
        lc = resolve("paper", algo)
        base = LearnerConfig(algo=algo)
        assert dataclasses.replace(lc, preset="paper") == base and lc.preset == "paper"
        # SPEC 3 values, spelt out
        assert (lc.gamma, lc.clip_eps, lc.batch_size, lc.epochs, lc.num_filters, lc.order,
                lc.keep_prob, lc.embed_dim, lc.tau) == (0.99, 0.2, 256, 4, 32, 3, 0.7, 32, 10)
        assert not lc.share_parameters and lc.minibatches == 1 and lc.advantage == "nstep"
        assert not lc.value_norm and not lc.normalise_advantages and not lc.normalise_shift
        assert lc.action_dist == "gaussian" and lc.firl_graph == "v2v"
        assert lc.per_agent_ratio == (algo == "mappo")  # MAPPO's own clip in both presets
        assert uses_paper_update(lc)


def test_tuned_preset_resolves_to_the_documented_table():
    documented = {"share_parameters": True, "minibatches": 4, "advantage": "gae",
                  "gae_lambda": 0.95, "value_norm": True, "normalise_advantages": True,
                  "per_agent_ratio": True, "normalise_shift": True, "action_dist": "tanh",
                  "bootstrap_truncation": True}
    for algo in ALGOS:
        lc = resolve("tuned", algo)
        want = {**documented, **({"share_parameters": False} if algo == "firl" else {})}
        assert {k: getattr(lc, k) for k in want} == want, algo
        assert lc.preset == "tuned"
        # everything else is the paper's
        for f in ("gamma", "clip_eps", "batch_size", "epochs", "lr_actor", "lr_value",
                  "max_grad_norm", "hidden", "num_filters", "order", "keep_prob", "tau"):
            assert getattr(lc, f) == getattr(LearnerConfig(), f), f
    assert set(preset_overrides("tuned", "qmix")) == {f for f, _, _ in INGREDIENTS.values()} | {
        "gae_lambda"}
    for name, (field, paper, tuned) in INGREDIENTS.items():
        assert getattr(resolve("paper", "qmix"), field) == paper, name
        assert getattr(resolve("tuned", "qmix"), field) == tuned, name


def test_overrides_win_and_bad_names_fail_in_one_line():
    lc = resolve("tuned", "qmix", {"minibatches": 8, "share_parameters": False})
    assert lc.minibatches == 8 and not lc.share_parameters and lc.value_norm
    with pytest.raises(ValueError, match="preset='fast' is invalid"):
        resolve("fast", "qmix")
    with pytest.raises(ValueError, match="unknown learner setting"):
        resolve("paper", "qmix", {"minibatchez": 2})
    with pytest.raises(ValueError, match="advantage='td' is invalid"):
        resolve("paper", "qmix", {"advantage": "td"})
    assert PRESETS == ("paper", "tuned")


# -- shared parameters ---------------------------------------------------------------------------

def test_shared_parameters_give_every_agent_the_same_action_for_the_same_input():
    torch.manual_seed(0)
    lrn = build_learner(resolve("tuned", "qmix", {"batch_size": 8}), N, D, S)
    obs = torch.randn(3, 1, D).expand(3, N, D).numpy()  # every agent sees the same o
    a, _ = lrn.act(obs, deterministic=True)
    assert (a == a[:, :1]).all() and not (a[0] == a[1]).all()
    # ... and with the slot one-hot, the same o gives slot-specific actions
    torch.manual_seed(0)
    actor = GaussianActor(N, D, share_parameters=True, agent_id=True)
    with torch.no_grad():
        actor.body.net[-1].weight.normal_()  # move the near-zero output layer
        mean, _ = actor(torch.as_tensor(obs))
    assert not torch.allclose(mean[:, 0], mean[:, 1])
    assert with_agent_id(torch.zeros(2, N, D))[0, :, D:].equal(torch.eye(N))
    critic = AgentCritic(N, D, share_parameters=True, agent_id=True)
    assert critic(torch.zeros(2, N, D)).shape == (2, N)


# -- the squashed Gaussian -------------------------------------------------------------------------

def test_squashed_log_prob_matches_a_monte_carlo_density_estimate():
    torch.manual_seed(0)
    actor = GaussianActor(1, 2, hidden=(8,), squash=(-3.0, 3.0), log_std_init=0.3)
    obs = torch.zeros(200_000, 1, 2)
    with torch.no_grad():
        u, logp = actor.sample(obs)
        a = actor.to_env(u)[:, 0]
        assert float(a.abs().max()) < 3.0  # always inside the bounds
        # the density at a few points from a histogram of 200k samples (bin width 0.05)
        mean, std = actor(obs[:1])
        for x in (-2.5, -1.0, 0.0, 0.7, 2.0):
            h = 0.025
            p_mc = float(((a > x - h) & (a < x + h)).double().mean()) / (2 * h)
            ux = torch.atanh(torch.tensor([[x / 3.0]]))
            p = float(actor.log_prob_from(mean, std, ux).exp())
            assert p_mc == pytest.approx(p, rel=0.05), x
        # log_prob of a stored sample equals the log-prob returned with it
        assert torch.allclose(actor.log_prob(obs[:100], u[:100]), logp[:100], atol=1e-5)
    # the density integrates to one over (-3, 3) (change of variables, no mass lost)
    xs = torch.linspace(-2.9999, 2.9999, 200_001)[:, None]
    dens = actor.log_prob_from(mean[0], std[0], torch.atanh(xs / 3.0)).exp()
    assert float(torch.trapezoid(dens[:, 0], xs[:, 0])) == pytest.approx(1.0, abs=2e-3)


def test_squashed_policy_executes_its_mean_action_in_test():
    torch.manual_seed(0)
    lrn = build_learner(resolve("paper", "qmix", {"action_dist": "tanh"}), N, D, S)
    with torch.no_grad():
        lrn.actor.body.net[-1].bias.fill_(5.0)  # a mean far outside the bounds
    obs = torch.randn(2, N, D).numpy()
    a, _ = lrn.act(obs, deterministic=True)
    assert (a > 2.9).all() and (a < 3.0).all()  # 3 tanh(mu), not mu = 5 clipped by the env
    u, _ = lrn.act(obs)
    executed = lrn.env_actions(u)
    assert (abs(executed) < 3.0).all()
    paper = build_learner(resolve("paper", "qmix"), N, D, S)
    u, _ = paper.act(obs)
    assert paper.env_actions(u) is u  # the paper's Gaussian: the env gets the sample


# -- GAE -----------------------------------------------------------------------------------------

def col(*xs):
    return torch.tensor(xs, dtype=torch.float64)[:, None]


def flags(*xs):
    return torch.tensor(xs, dtype=torch.bool)[:, None]


def test_gae_against_hand_worked_numbers():
    # gamma 0.5, lambda 0.5, r = [1, 2, 3], V = [1, 2, 3], V(o_3) = 4, no done:
    # delta2 = 3 + 0.5*4 - 3 = 2;  delta1 = 2 + 0.5*3 - 2 = 1.5;  delta0 = 1 + 0.5*2 - 1 = 1
    # A2 = 2;  A1 = 1.5 + 0.25*2 = 2;  A0 = 1 + 0.25*2 = 1.5
    a = gae_advantages(col(1, 2, 3), col(1, 2, 3), col(0, 0, 4), flags(0, 0, 0), 0.5, 0.5)
    assert torch.allclose(a, col(1.5, 2.0, 2.0))
    # a collision at step 1: delta1 = 2 - 2 = 0 (no bootstrap), A1 = 0, A0 = 1 + 0.25*0 = 1;
    # step 2 starts a new episode: A2 = 2 as before
    a = gae_advantages(col(1, 2, 3), col(1, 2, 3), col(0, 99, 4), flags(0, 1, 0), 0.5, 0.5)
    assert torch.allclose(a, col(1.0, 0.0, 2.0))
    # truncated at step 1 with V(final o_2) = 10: delta1 = 2 + 5 - 2 = 5, A1 = 5,
    # A0 = delta0 + 0.25*5 = (1 + 0.5*2 - 1) + 1.25 = 2.25
    a = gae_advantages(col(1, 2, 3), col(1, 2, 3), col(0, 10, 4), flags(0, 0, 0), 0.5, 0.5,
                       truncated=flags(0, 1, 0))
    assert torch.allclose(a, col(2.25, 5.0, 2.0))
    # lambda 0: the one-step TD errors
    a = gae_advantages(col(1, 2, 3), col(1, 2, 3), col(0, 0, 4), flags(0, 0, 0), 0.5, 0.0)
    assert torch.allclose(a, col(1.0, 1.5, 2.0))
    with pytest.raises(ValueError, match="lam"):
        gae_advantages(col(1), col(1), col(1), flags(0), 0.5, 1.5)


def test_gae_with_lambda_one_is_the_papers_segment_advantage():
    g = torch.Generator().manual_seed(3)
    r, v, nv = (torch.randn(40, 3, generator=g, dtype=torch.float64) for _ in range(3))
    term = torch.rand(40, 3, generator=g) < 0.1
    cut = (torch.rand(40, 3, generator=g) < 0.1) & ~term
    a = gae_advantages(r, v, nv, term, 0.97, 1.0, truncated=cut)
    assert torch.allclose(a, discounted_returns(r, term, nv, 0.97, truncated=cut) - v)


# -- value normalisation -----------------------------------------------------------------------------

def test_value_norm_round_trips_and_tracks_the_statistics():
    vn = ValueNorm(())
    x = torch.randn(1000, dtype=torch.float64) * 7 + 20
    vn.update(x)
    mean, std = vn.mean_std()
    assert float(mean) == pytest.approx(float(x.mean()), rel=1e-4)
    assert float(std) == pytest.approx(float(x.std(unbiased=False)), rel=1e-3)
    y = torch.tensor([5.0, 20.0, 40.0])
    assert torch.allclose(vn.denormalize(vn.normalize(y)), y, atol=1e-5)
    z = vn.normalize(x.float())
    assert float(z.mean()) == pytest.approx(0.0, abs=1e-3)
    assert float(z.std()) == pytest.approx(1.0, abs=1e-2)
    # per-agent statistics with a weight: agent 1's rows are ignored where absent
    vn2 = ValueNorm((2,))
    vals = torch.stack([torch.full((10,), 3.0), torch.cat([torch.full((5,), 1.0),
                                                            torch.full((5,), 100.0)])], -1)
    w = torch.ones(10, 2, dtype=torch.bool)
    w[5:, 1] = False
    vn2.update(vals, w)
    mean2, _ = vn2.mean_std()
    assert torch.allclose(mean2, torch.tensor([3.0, 1.0]))
    state = vn2.state_dict()
    vn3 = ValueNorm((2,))
    vn3.load_state_dict(state)
    assert torch.equal(vn3.mean_std()[0], mean2)


# -- FIRL consensus ---------------------------------------------------------------------------------

def test_metropolis_hastings_consensus_keeps_the_mean_and_converges_on_a_connected_graph():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(6, 3, 2, generator=g, dtype=torch.float64)
    path = torch.zeros(6, 6, dtype=torch.bool)  # 0-1-2-3-4-5: connected, sparse
    for i in range(5):
        path[i, i + 1] = path[i + 1, i] = True
    for adj in (path, ring_graph(6), complete_graph(6)):
        w = metropolis_hastings_weights(adj)
        assert torch.allclose(w, w.t()) and torch.allclose(w.sum(1), torch.ones(6, dtype=w.dtype))
        assert (w >= 0).all()
        y = x.clone()
        for _ in range(400):
            y = mix(w, y)
            assert torch.allclose(y.mean(0), x.mean(0), atol=1e-12)
        assert torch.allclose(y, x.mean(0).expand_as(y), atol=1e-8)
    # one MH step on the complete graph is the exact average (FedAvg)
    assert torch.allclose(mix(metropolis_hastings_weights(complete_graph(6)), x),
                          x.mean(0).expand_as(x))
    # two components: each converges to its own mean, not the global one
    split = torch.zeros(6, 6, dtype=torch.bool)
    split[0, 1] = split[1, 0] = split[3, 4] = split[4, 3] = True
    y = x.clone()
    w = metropolis_hastings_weights(split)
    for _ in range(200):
        y = mix(w, y)
    assert torch.allclose(y[0], x[:2].mean(0)) and torch.allclose(y[2], x[2])


def _firl(graph, tau):
    torch.manual_seed(0)
    return build_learner(LearnerConfig(algo="firl", batch_size=8, epochs=2, tau=tau,
                                       firl_graph=graph), N, D, S)


def test_firl_v2v_round_mixes_over_g_t_and_counts_what_is_sent():
    lrn = _firl("v2v", tau=2)
    v2v = torch.zeros(2, N, N, dtype=torch.bool)
    v2v[0, 0, 1] = v2v[0, 1, 0] = True  # env 0: agents 0 and 1 in range
    v2v[1, 2, 3] = v2v[1, 3, 2] = True  # env 1: agents 2 and 3
    lrn.update(_segment(seed=1, graph=v2v))
    before = [p.detach().clone() for p in lrn.shared_parameters()]
    lrn.update(_segment(seed=2, graph=v2v))  # this update ends with a round
    # recompute: the same learner without the round, then MH mixing over the union graph
    ref = _firl("v2v", tau=100)
    ref.update(_segment(seed=1, graph=v2v))
    ref.update(_segment(seed=2, graph=v2v))
    w = metropolis_hastings_weights(v2v.any(0))
    for p, q in zip(lrn.shared_parameters(), ref.shared_parameters()):
        assert torch.allclose(p, mix(w, q), atol=1e-6)
        assert torch.allclose(p.mean(0), q.mean(0), atol=1e-6)  # the mean is kept
    assert any(not torch.equal(a, b) for a, b in zip(before, lrn.shared_parameters()))
    # 4 directed messages of N_para numbers, per 2 updates
    assert lrn.numbers_sent == 4 * lrn.n_para
    c = communication_overhead(lrn, N)
    assert c["comm_counted"] and c["comm_overhead_per_update"] == 4 * lrn.n_para / 2
    ring = _firl("ring", tau=1)
    ring.update(_segment(seed=1))
    assert ring.numbers_sent == 2 * N * ring.n_para
    with pytest.raises(ValueError, match="firl_graph"):
        LearnerConfig(algo="firl", firl_graph="star")


def test_firl_with_a_huge_tau_is_ippo_from_a_common_start():
    firl = _firl("v2v", tau=10**9)
    torch.manual_seed(0)
    ippo = build_learner(LearnerConfig(algo="ippo", batch_size=8, epochs=2), N, D, S)
    with torch.no_grad():  # IPPO from FIRL's common initial model
        for p, q in zip(ippo.parameters(), firl.parameters()):
            p.copy_(q)
    for k in range(3):
        torch.manual_seed(k)
        lf = firl.update(_segment(seed=k))
        torch.manual_seed(k)
        li = ippo.update(_segment(seed=k))
        assert lf["actor_loss"] == li["actor_loss"]
    assert firl.consensus_rounds == 0 and firl.numbers_sent == 0
    for p, q in zip(firl.parameters(), ippo.parameters()):
        assert torch.equal(p, q)


# -- the minibatch update and the diagnostics ---------------------------------------------------------

@pytest.mark.parametrize("algo", ALGOS)
def test_tuned_update_takes_minibatch_steps_and_logs_the_diagnostics(algo):
    torch.manual_seed(0)
    lc = resolve("tuned", algo, {"batch_size": 8, "epochs": 2})
    lrn = build_learner(lc, N, D, S)
    seg = _segment(t=8, graph=torch.ones(2, N, N, dtype=torch.bool))
    u, logp = lrn.act(seg.obs.numpy())
    seg.actions, seg.logp = torch.as_tensor(u), torch.as_tensor(logp)
    calls = []
    opt_step = lrn.actor_opt.step
    lrn.actor_opt.step = lambda *a, **k: (calls.append(1), opt_step(*a, **k))[1]
    logs = lrn.update(seg)
    assert len(calls) == 2 * 4  # epochs x minibatches
    for k in ("approx_kl", "clip_fraction", "explained_variance", "action_spread",
              "actor_grad_norm", "value_grad_norm"):
        assert math.isfinite(logs[k]), k
    assert logs["approx_kl"] >= 0 and 0 <= logs["clip_fraction"] <= 1
    assert logs["explained_variance"] <= 1
    if lc.share_parameters:
        assert lrn.actor.body.net[0].weight.shape[0] == 1
    # ValueNorm moved away from its initial statistics and travels in the checkpoint
    assert float(lrn.value_normalizer.debiasing_term.min()) > 0
    assert any("value_normalizer" in k for k in lrn.checkpoint_state()["model"])


def test_action_spread_is_zero_for_shared_parameters_and_positive_for_separate_ones():
    seg = _segment()
    shared = build_learner(resolve("tuned", "qmix"), N, D, S)
    same = seg.obs[:, :, :1].expand_as(seg.obs).contiguous()
    seg_same = dataclasses.replace(seg, obs=same)
    assert shared.update(seg_same)["action_spread"] == pytest.approx(0.0, abs=1e-7)
    separate = build_learner(resolve("paper", "qmix"), N, D, S)
    assert separate.update(seg_same)["action_spread"] > 0


# -- the CLI -------------------------------------------------------------------------------------------

QUICK = ["--horizon", "30", "--batch", "16", "--epochs", "2", "--test-episodes", "2",
         "--episodes", "2", "--eval-every", "2", "--no-progress", "--json"]


def test_train_preset_goes_into_the_run_config_with_every_value(tmp_path, capsys):
    argv = ["train", "--algo", "svmix", "--preset", "tuned", "--minibatches", "2",
            "--share-parameters", "off", "--runs-dir", str(tmp_path), *QUICK]
    assert main(argv) == 0
    capsys.readouterr()
    run = tmp_path / "figureeight1-v2" / "svmix" / "seed0"
    cfg = yaml.safe_load((run / "config.yaml").read_text())["learner"]
    want = {**dataclasses.asdict(resolve("tuned", "svmix", {"minibatches": 2, "batch_size": 16,
                                                            "epochs": 2,
                                                            "share_parameters": False}))}
    want["hidden"] = list(want["hidden"])
    assert cfg == want and cfg["preset"] == "tuned" and cfg["minibatches"] == 2
    rows = list(csv.DictReader(open(run / "train.csv")))
    for k in ("approx_kl", "clip_fraction", "explained_variance", "action_spread",
              "actor_grad_norm", "value_grad_norm"):
        assert math.isfinite(float(rows[-1][k])), k
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    acc = EventAccumulator(str(run / "tb"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/approx_kl", "train/explained_variance", "train/action_spread",
            "train/actor_grad_norm", "train/value_grad_norm"} <= tags
    # resume uses the saved (tuned) config
    assert main(["train", "--algo", "svmix", "--runs-dir", str(tmp_path), "--resume",
                 "--episodes", "3", "--no-progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes_trained"] == 3


def test_bad_preset_and_switch_values_are_one_line_errors(tmp_path, capsys):
    assert main(["train", "--preset", "fast", "--runs-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and len(err.strip().splitlines()) == 1
    assert main(["train", "--value-norm", "maybe", "--runs-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "expected on or off" in err and len(err.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())  # nothing written


def test_sweep_and_reproduce_pass_the_preset_to_every_run(tmp_path, capsys):
    assert main(["sweep", "--scenarios", "figureeight1", "--algos", "qmix,firl", "--seeds", "0",
                 "--episodes", "2", "--preset", "tuned", "--runs-dir", str(tmp_path),
                 "--dry-run", "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert {r["key"] for r in runs} == {"figureeight1-v2/qmix-preset=tuned/seed0",
                                        "figureeight1-v2/firl-preset=tuned/seed0"}
    assert all(r["argv"][-2:] == ["--preset", "tuned"] for r in runs)
    assert main(["reproduce", "--quick", "--preset", "tuned", "--dry-run", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["sweep"]
    assert out["runs_dir"].endswith("reproduce-quick-tuned")
    assert all(r["argv"][-2:] == ["--preset", "tuned"] for r in out["runs"])
    assert main(["sweep", "--scenarios", "figureeight1", "--algos", "qmix", "--seeds", "0",
                 "--episodes", "2", "--preset", "tuned", "--set", "preset=paper,tuned",
                 "--runs-dir", str(tmp_path), "--dry-run"]) != 0
    assert "give the preset once" in capsys.readouterr().err


def test_ablation_table_pools_test_episodes_of_finished_runs(tmp_path):
    from svmix.experiments.report.ablation import collect, markdown, table_rows
    for variant, seed, us in (("qmix-preset=paper", 0, [0.1, 0.2]),
                              ("qmix-preset=paper", 1, [0.3, 0.4]),
                              ("qmix-preset=tuned", 0, [0.5, 0.5])):
        run = tmp_path / "variants" / variant / "figureeight1-v2" / "qmix" / f"seed{seed}"
        run.mkdir(parents=True)
        with open(run / "metrics.csv", "w") as f:
            f.write("episode,test_index,utility,mean_speed,collided,length\n")
            for e in (0, 10, 20):
                for i, u in enumerate(us):
                    f.write(f"{e},{i},{u if e else 0.0},1.0,{int(e == 20 and i == 0)},10\n")
        with open(run / "train.csv", "w") as f:
            f.write("episode,approx_kl,clip_fraction,action_spread,explained_variance\n")
            f.write("10,0.001,0.01,0.2,0.5\n20,0.003,0.03,0.4,0.7\n")
        (run / "summary.json").write_text(json.dumps({"wall_s": 12.0, "episodes_trained": 20}))
    plain = tmp_path / "plain" / "figureeight1-v2" / "qmix" / "seed0"
    plain.mkdir(parents=True)
    (plain / "metrics.csv").write_text("episode,test_index,utility,mean_speed,collided,length\n")
    groups = collect([tmp_path])
    assert sorted(groups) == ["qmix", "qmix-preset=paper", "qmix-preset=tuned"]
    del groups["qmix"]
    rows = {r["variant"]: r for r in table_rows(groups, 10, 20, reps=200)}
    paper = rows["qmix-preset=paper"]
    # pooled tests at episodes 10 and 20: [.1,.2,.1,.2,.3,.4,.3,.4] -> IQM of the middle half
    assert paper["iqm"] == pytest.approx(np.mean([0.2, 0.2, 0.3, 0.3]))
    assert paper["seed_means"] == pytest.approx([0.15, 0.35])
    assert paper["collided_rate"] == pytest.approx(2 / 8) and paper["n_tests"] == 8
    assert paper["lo"] <= paper["iqm"] <= paper["hi"] and paper["wall_s"] == [12.0, 12.0]
    assert paper["approx_kl"] == pytest.approx(0.002)
    assert rows["qmix-preset=tuned"]["iqm"] == pytest.approx(0.5)
    assert table_rows(groups, 10, 30) == []  # no run reached episode 30: nothing reported
    assert "qmix-preset=tuned" in markdown(list(rows.values()), 10, 20)


def test_ablation_collect_follows_symlinked_run_folders(tmp_path):
    from svmix.experiments.report.ablation import collect
    real = tmp_path / "elsewhere" / "figureeight1-v2" / "qmix-preset=tuned" / "seed0"
    real.mkdir(parents=True)
    (real / "metrics.csv").write_text("episode,test_index,utility,mean_speed,collided,length\n")
    linked = tmp_path / "table" / "figureeight1-v2" / "qmix-preset=tuned"
    linked.mkdir(parents=True)
    (linked / "seed0").symlink_to(real, target_is_directory=True)
    (tmp_path / "table" / "base").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    groups = collect([tmp_path / "table"])
    # the linked seed folder and the seed folder inside the linked tree are both found
    assert sorted(str(p.relative_to(tmp_path / "table")) for p in groups["qmix-preset=tuned"]) == [
        "base/figureeight1-v2/qmix-preset=tuned/seed0", "figureeight1-v2/qmix-preset=tuned/seed0"]
