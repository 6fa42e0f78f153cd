"""The learners without (or beyond) value decomposition: ippo, mappo (central mixer), firl;
the algo registry; the communication-overhead accounting; smoke and resume runs."""

import csv
import json

import pytest
import torch

from svmix.algos.firl import FIRL
from svmix.algos.ippo import IndependentPPO, clip_grad_norm_per_agent_
from svmix.algos.mappo import MAPPO
from svmix.algos.registry import (LearnerConfig, algo_names, build_learner,
                                  communication_overhead)
from svmix.algos.vd_ppo import VDPPO, Segment, bootstrap_rows, segment_returns
from svmix.cli import main
from svmix.registry import resolve
from svmix.nn.mixers import MIXERS, CentralCritic, Mixer, make_mixer, register_mixer

N, D, S = 4, 5, 6


def _segment(t=6, b=2, n=N, d=D, s=S, seed=0, absent=None, term_at=None):
    """Random segment (T,B); slot ``absent`` empty throughout; a collision at row term_at."""
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(t, b, n, dtype=torch.bool)
    if absent is not None:
        mask[..., absent] = False
    terminated = torch.zeros(t, b, dtype=torch.bool)
    if term_at is not None:
        terminated[term_at, 0] = True
    valid = torch.ones(t, b, dtype=torch.bool)
    if term_at is not None:
        valid[term_at + 1:, 0] = False
    obs = torch.randn(t, b, n, d, generator=g)
    return Segment(obs=obs, state=torch.randn(t, b, s, generator=g), mask=mask,
                   actions=torch.randn(t, b, n, generator=g), logp=-torch.rand(t, b, n, generator=g),
                   rewards=torch.randn(t, b, generator=g), terminated=terminated,
                   truncated=torch.zeros(t, b, dtype=torch.bool),
                   next_obs=torch.randn(t, b, n, d, generator=g),
                   next_state=torch.randn(t, b, s, generator=g), next_mask=mask.clone(),
                   valid=valid)


def _learner(algo, n=N, d=D, s=S, **kw):
    torch.manual_seed(0)
    return build_learner(LearnerConfig(algo=algo, batch_size=8, epochs=2, **kw), n, d, s)


def _agent_slice(module, i):
    return torch.cat([p[i].detach().reshape(-1) for p in module.parameters()])


# -- the central mixer (MAPPO's V(s_t)) -------------------------------------------------------

@pytest.mark.parametrize("lead", [(), (5,), (4, 3)])
def test_central_mixer_shape_and_mask(lead):
    torch.manual_seed(0)
    mixer = make_mixer("central", N, S, D, hidden=(16, 16))
    assert isinstance(mixer, CentralCritic) and isinstance(mixer, Mixer)
    values = torch.randn(*lead, N, requires_grad=True)
    state = torch.randn(*lead, S)
    mask = torch.ones(*lead, N, dtype=torch.bool)
    mask[..., 1] = False
    out = mixer(values, state, mask)
    assert out.shape == lead
    # mask=None means every slot present
    full = torch.ones(*lead, N, dtype=torch.bool)
    assert torch.equal(mixer(values, state, None), mixer(values, state, full))
    # The V_i are never read: junk (even nan) in any slot, present or absent, changes nothing.
    junk = torch.full_like(values, float("nan"))
    assert torch.equal(mixer(junk, state, mask), out)
    # ...but the mask is an input: which slots are filled changes the value.
    assert not torch.allclose(mixer(values, state, full), out)
    # gradients reach the critic, not the per-agent values
    out.sum().backward()
    assert values.grad is None
    assert all(p.grad is not None and torch.any(p.grad != 0) for p in mixer.parameters())
    with pytest.raises(ValueError, match="agents"):
        mixer(torch.randn(*lead, N + 1), state, None)


# -- the registry --------------------------------------------------------------------------

def test_every_registered_mixer_is_an_algo_and_others_are_listed():
    names = algo_names()
    assert set(MIXERS) <= set(names)
    assert {"ippo", "firl", "mappo", "idm", "central"} <= set(names)
    assert isinstance(_learner("ippo"), IndependentPPO) and not isinstance(_learner("ippo"), FIRL)
    assert isinstance(_learner("firl"), FIRL)
    assert isinstance(_learner("mappo"), MAPPO)
    # a mixer name not in the paper's list (vmix, the alias of qmix) gets the same mixer and
    # the same constructor arguments, read from the config by name
    vmix, qmix = _learner("vmix", embed_dim=8), _learner("qmix", embed_dim=8)
    assert type(vmix) is VDPPO and type(vmix.mixer) is type(qmix.mixer)
    assert vmix.mixer.embed_dim == 8 == qmix.mixer.embed_dim


def test_config_validation():
    with pytest.raises(ValueError, match="tau"):
        LearnerConfig(algo="firl", tau=0)
    with pytest.raises(ValueError, match="algo"):
        LearnerConfig(algo="idm")
    with pytest.raises(ValueError, match="keep_prob"):  # the base class's checks still run
        LearnerConfig(algo="ippo", keep_prob=2.0)
    assert LearnerConfig(algo="mappo").per_agent_ratio  # MAPPO's per-agent clip, recorded
    assert LearnerConfig(algo="firl", hidden=[32, 32]).hidden == (32, 32)
    with pytest.raises(ValueError, match="share_parameters"):
        _learner("firl", share_parameters=True)


def test_a_new_mixer_trains_under_its_own_name(tmp_path, capsys):
    @register_mixer("_test_mean")
    class MeanMixer(Mixer):
        def forward(self, values, state, mask=None, obs=None):
            m = self._mask(values, mask).to(values.dtype)
            return (values * m).sum(-1) / m.sum(-1).clamp(min=1.0)

    try:
        argv = ["train", "--algo", "_test_mean", "--episodes", "1", "--horizon", "10",
                "--batch", "8", "--epochs", "1", "--test-episodes", "1", "--runs-dir",
                str(tmp_path), "--no-progress", "--no-tensorboard", "--json"]
        assert main(argv) == 0
        s = json.loads(capsys.readouterr().out)
        assert s["algo"] == "_test_mean" and s["comm_overhead_per_update"] == 7 * 8
    finally:
        del MIXERS["_test_mean"]


# -- ippo ------------------------------------------------------------------------------------

def test_ippo_returns_are_per_agent_segment_returns():
    lrn = _learner("ippo", gamma=0.9)
    seg = _segment(term_at=2)
    seg.next_mask[-1, 1, 2] = False  # slot 2 of env 1 empty at the bootstrap row
    g = lrn.returns(seg)
    assert g.shape == (6, 2, N) and not g.requires_grad
    with torch.no_grad():
        v_next = lrn.critic(seg.next_obs)
    need = bootstrap_rows(seg, False)  # as the VD learner: V read only where bootstrapped
    for i in range(N):
        nv = torch.where(need & seg.next_mask[..., i], v_next[..., i], 0.0)
        assert torch.allclose(g[..., i], segment_returns(seg, nv, 0.9, False), atol=1e-6)
    # collided env 0: row 2 is r_2 alone for every agent (no bootstrap past a collision)
    assert torch.allclose(g[2, 0], seg.rewards[2, 0].expand(N))
    # the empty slot bootstraps 0: its last-row return is the reward alone
    assert torch.allclose(g[-1, 1, 2], seg.rewards[-1, 1])


def test_ippo_agents_are_independent_and_absent_agents_do_not_move():
    seg = _segment(absent=3)
    a = _learner("ippo")
    a.update(seg)
    # perturb agent 1's data only: agent 0's update is unchanged, agent 1's is not
    seg2 = _segment(absent=3)
    seg2.obs[..., 1, :] += 1.0
    seg2.actions[..., 1] += 0.5
    b = _learner("ippo")
    b.update(seg2)
    start = _learner("ippo")
    for mod in ("actor", "critic"):
        ma, mb, m0 = getattr(a, mod), getattr(b, mod), getattr(start, mod)
        assert torch.equal(_agent_slice(ma, 0), _agent_slice(mb, 0))
        assert not torch.equal(_agent_slice(ma, 1), _agent_slice(mb, 1))
        assert not torch.equal(_agent_slice(ma, 0), _agent_slice(m0, 0))
        assert torch.equal(_agent_slice(ma, 3), _agent_slice(m0, 3))  # slot 3 never present


def test_per_agent_gradient_clip():
    w = torch.nn.Parameter(torch.zeros(3, 2))
    w.grad = torch.tensor([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]])
    norms = clip_grad_norm_per_agent_([w], 1.0)
    assert torch.allclose(norms, torch.tensor([5.0, 0.5, 0.0]))
    assert torch.allclose(w.grad, torch.tensor([[0.6, 0.8], [0.3, 0.4], [0.0, 0.0]]), atol=1e-5)


# -- mappo -----------------------------------------------------------------------------------

def test_mappo_trains_the_central_critic_with_per_agent_ratios():
    lrn = _learner("mappo")
    assert lrn.config.per_agent_ratio and isinstance(lrn.mixer, CentralCritic)
    before = {k: v.clone() for k, v in lrn.state_dict().items()}
    logs = lrn.update(_segment(absent=3))
    changed = {k.split(".")[0] for k, v in lrn.state_dict().items() if not torch.equal(v, before[k])}
    assert changed == {"actor", "mixer"}  # the per-agent critics are not used
    assert all(torch.isfinite(torch.tensor(v)) for v in logs.values())
    counts = lrn.parameter_counts()
    assert counts["critic_per_agent"] == 0 and counts["mixer"] == sum(
        p.numel() for p in lrn.mixer.parameters())


# -- firl ------------------------------------------------------------------------------------

def _all_agents_equal(lrn):
    return all(torch.equal(p, p[:1].expand_as(p)) for p in lrn.shared_parameters())


def test_firl_consensus_makes_agents_identical_and_they_drift_between_rounds():
    # firl_graph="complete": FedAvg through the central agent
    lrn = _learner("firl", tau=3, firl_graph="complete")
    assert _all_agents_equal(lrn)  # common start: the central agent's initial model
    lrn.update(_segment(seed=1))
    assert not _all_agents_equal(lrn) and lrn.consensus_rounds == 0  # local step: drift
    lrn.update(_segment(seed=2))
    assert not _all_agents_equal(lrn)
    pre = [p.detach().clone() for p in lrn.shared_parameters()]
    # the third update ends with a consensus round: everybody holds the average
    logs = lrn.update(_segment(seed=3))
    assert lrn.consensus_rounds == 1 and logs["consensus_rounds"] == 1.0
    assert _all_agents_equal(lrn)
    # theta_ref + mean_i(theta_i - theta_ref) = mean_i theta_i of the post-update parameters
    post_update = _learner("firl", tau=100, firl_graph="complete")
    for k in (1, 2, 3):
        post_update.update(_segment(seed=k))
    for p, q in zip(lrn.shared_parameters(), post_update.shared_parameters()):
        assert torch.allclose(p[0], q.mean(0), atol=1e-6)
    assert any(not torch.equal(a, b) for a, b in zip(pre, lrn.shared_parameters()))
    lrn.update(_segment(seed=4))
    assert not _all_agents_equal(lrn)  # and drift apart again


def test_firl_n_para_counts_what_is_sent():
    lrn = _learner("firl", n=7, d=9, s=42)
    sent = sum(p[0].numel() for p in [*lrn.actor.parameters(), *lrn.critic.parameters()])
    assert lrn.n_para == sent == 9795 == lrn.parameter_counts()["agent_total"]


# -- communication overhead (SPEC 4) -----------------------------------------------------------

def test_communication_overhead_in_the_papers_setting():
    n, d, s = 7, 9, 42  # figureeight1: N = 7; N_epoch * N_batch = 4 * 256 = 1024
    for algo in ("svmix", "qmix", "vdn", "mgan", "mappo"):
        lrn = build_learner(LearnerConfig(algo=algo, batch_size=256, epochs=4), n, d, s)
        assert communication_overhead(lrn, n)["comm_overhead_per_update"] == 7168
    firl = build_learner(LearnerConfig(algo="firl", tau=10, firl_graph="complete"), n, d, s)
    c = communication_overhead(firl, n)
    assert c["n_para"] == 9795 and c["tau"] == 10
    assert c["comm_overhead_per_update"] == pytest.approx(7 * 9795 / 10) == 6856.5
    # with the paper's N_para the same formula gives its table's 8,157.1
    assert 7 * 11653 / 10 == pytest.approx(8157.1)
    ippo = build_learner(LearnerConfig(algo="ippo"), n, d, s)
    assert communication_overhead(ippo, n)["comm_overhead_per_update"] == 0


# -- runs through the CLI ----------------------------------------------------------------------

QUICK = ["--horizon", "30", "--batch", "16", "--epochs", "2", "--test-episodes", "2",
         "--no-progress", "--no-tensorboard", "--json"]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("scenario", ["figureeight1", "merge1"])
@pytest.mark.parametrize("algo", ["ippo", "mappo", "firl"])
def test_new_algo_smoke_runs(tmp_path, algo, scenario, capsys):
    argv = ["train", "--scenario", scenario, "--algo", algo, "--episodes", "3", "--eval-every",
            "2", "--tau", "2", "--runs-dir", str(tmp_path), *QUICK]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    run = tmp_path / resolve(scenario) / algo / "seed0"
    for name in ("config.yaml", "metrics.csv", "train.csv", "curve.png", "summary.json",
                 "checkpoints/latest.pt", "checkpoints/final.pt"):
        assert (run / name).is_file(), name
    assert [int(r["episode"]) for r in _rows(run / "metrics.csv")] == [0, 0, 2, 2, 3, 3]
    train = _rows(run / "train.csv")
    assert [int(r["episode"]) for r in train] == [1, 2, 3]
    assert all(int(r["updates"]) == 2 for r in train)  # 30 steps in segments of 16
    for col in ("value_loss", "actor_loss", "clip_fraction", "entropy"):
        assert float(train[-1][col]) == float(train[-1][col])  # finite, not nan
    assert s["algo"] == algo and s == json.loads((run / "summary.json").read_text())
    n = 7 if scenario == "figureeight1" else 13
    if algo == "firl":
        assert s["tau"] == 2 and s["n_para"] == s["parameter_counts"]["agent_total"]
        # counted: the v2v graph's directed edges x N_para per round, per update
        assert s["comm_counted"] and s["firl_graph"] == "v2v"
        assert s["comm_overhead_per_update"] == pytest.approx(
            s["comm_numbers_sent"] / (3 * 2))  # 3 episodes x 2 updates
        assert s["comm_numbers_sent"] % s["n_para"] == 0
        assert "firl:" in (run / "config.yaml").read_text()
    elif algo == "mappo":
        assert s["comm_overhead_per_update"] == n * 2 * 16
    else:
        assert s["comm_overhead_per_update"] == 0
    assert main(["eval", "--run", str(run), "--episodes", "2", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["episodes"]) == 2


def test_firl_resume_restores_the_consensus_state(tmp_path):
    # 30 steps in segments of 8 = 4 updates per episode; tau = 3 puts rounds mid-episode, so
    # a wrong counter after resume would move every later round.
    common = ["--scenario", "figureeight1", "--algo", "firl", "--seed", "0", "--eval-every",
              "2", "--tau", "3", "--horizon", "30", "--batch", "8", "--epochs", "1",
              "--test-episodes", "2", "--no-progress", "--no-tensorboard", "--json"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["train", *common, "--episodes", "4", "--runs-dir", str(a)]) == 0
    assert main(["train", *common, "--episodes", "2", "--runs-dir", str(b)]) == 0
    mid = torch.load(b / "figureeight1-v2/firl/seed0/checkpoints/latest.pt", weights_only=False)
    assert {k: v for k, v in mid["policy"]["firl"].items() if k != "numbers_sent"} == {
        "updates_done": 8, "consensus_rounds": 2, "tau": 3}
    assert main(["train", *common, "--episodes", "4", "--runs-dir", str(b), "--resume"]) == 0
    ra, rb = (p / "figureeight1-v2" / "firl" / "seed0" for p in (a, b))
    assert (ra / "metrics.csv").read_text() == (rb / "metrics.csv").read_text()
    fa = torch.load(ra / "checkpoints" / "final.pt", weights_only=False)["policy"]
    fb = torch.load(rb / "checkpoints" / "final.pt", weights_only=False)["policy"]
    assert fa["firl"] == fb["firl"]
    assert {k: v for k, v in fa["firl"].items() if k != "numbers_sent"} == {
        "updates_done": 16, "consensus_rounds": 5, "tau": 3}
    assert fa["model"].keys() == fb["model"].keys()
    assert all(torch.equal(fa["model"][k], fb["model"][k]) for k in fa["model"])
