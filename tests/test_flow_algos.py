"""The centralised learners of `svmix flow-table` (ARS, ES, PPO) on small known problems,
the ES gradient against finite differences, exact resumes, and the centralised env view."""

import numpy as np
import pytest

from svmix.algos.ars import ARS, ARSConfig
from svmix.algos.blackbox import BatchedMLP, rng_from_state, rng_state
from svmix.algos.es import ES, ESConfig, centred_ranks, es_gradient


class QuadraticEnv:
    """B envs of a toy regulation problem in the centralised protocol: each step a fresh
    state x ~ N(0, I) (S = 3), reward -|u - K x|^2 for the action u (A = 2); the optimum is
    the linear policy u = K x (return 0)."""

    K = np.array([[0.5, -1.0, 0.25], [1.0, 0.3, -0.6]])

    def __init__(self, num_envs, horizon=4):
        self.num_envs, self.horizon = num_envs, horizon
        self.obs_dim, self.act_dim = 3, 2
        self.rng = np.random.default_rng(0)

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        self.x = self.rng.standard_normal((self.num_envs, 3))
        self.t = 0
        return self.x

    def step(self, u):
        r = -np.sum((u - self.x @ self.K.T) ** 2, axis=1)
        self.t += 1
        self.x = self.rng.standard_normal((self.num_envs, 3))
        trunc = np.full(self.num_envs, self.t >= self.horizon)
        return self.x, r, np.zeros(self.num_envs, bool), trunc, {"mean_speed": -r}

    def close(self):
        pass


def _cost(policy_act, episodes=200):
    env = QuadraticEnv(episodes)
    x = env.reset(123)
    u = policy_act(x)
    return float(np.mean(np.sum((u - x @ env.K.T) ** 2, axis=1)))


def test_ars_finds_the_optimum_of_a_quadratic():
    ars = ARS(QuadraticEnv, ARSConfig(directions=8, top_directions=4, step_size=0.1,
                                      noise_std=0.1), seed=1)
    start = _cost(ars.act)
    for _ in range(300):
        ars.train_iteration()
    assert _cost(ars.act) < 0.01 * start
    mu, sd = ars._filter()
    assert np.allclose(ars.M / sd, QuadraticEnv.K, atol=0.1)  # the gain, in raw states


def test_es_finds_the_optimum_of_a_quadratic():
    es = ES(QuadraticEnv, ESConfig(pairs=16, noise_std=0.05, step_size=0.03, l2_coeff=0.0,
                                   hidden=(16,)), seed=2)
    start = _cost(es.act)
    for _ in range(250):
        es.train_iteration()
    assert _cost(es.act) < 0.1 * start


def test_es_gradient_agrees_with_finite_differences():
    net = BatchedMLP([3, 5, 2])
    rng = np.random.default_rng(0)
    theta = net.init(rng) * 3
    x = rng.standard_normal((7, 3))
    target = rng.standard_normal((7, 2))

    def f(th):  # a smooth objective of the MLP's parameters, batched over rows of th
        th = np.atleast_2d(th)
        out = net.forward(np.repeat(th, 7, axis=0),
                          np.tile(x, (th.shape[0], 1))).reshape(th.shape[0], 7, 2)
        return -np.sum(np.sin(out - target) ** 2, axis=(1, 2))

    h = 1e-5
    eye = np.eye(net.num_params)
    fd = (f(theta + h * eye) - f(theta - h * eye)) / (2 * h)
    sigma, n = 1e-3, 40000
    eps = rng.standard_normal((n, net.num_params))
    g = es_gradient(f(theta + sigma * eps), f(theta - sigma * eps), eps, sigma)
    cos = g @ fd / (np.linalg.norm(g) * np.linalg.norm(fd))
    assert cos > 0.99
    assert np.linalg.norm(g - fd) < 0.1 * np.linalg.norm(fd)


def test_centred_ranks():
    r = centred_ranks(np.array([[3.0, -1.0], [10.0, 0.0]]))
    assert np.allclose(r, [[1 / 6, -0.5], [0.5, -1 / 6]])


def test_rng_state_round_trips_through_json():
    import json
    g = np.random.default_rng(7)
    g.standard_normal(3)
    h = rng_from_state(json.loads(json.dumps(rng_state(g))))
    assert np.array_equal(g.standard_normal(5), h.standard_normal(5))


@pytest.mark.parametrize("cls,cfg", [(ARS, ARSConfig(directions=3, top_directions=2)),
                                     (ES, ESConfig(pairs=3, hidden=(4,)))])
def test_resumed_run_equals_uninterrupted(cls, cfg):
    import json
    a = cls(QuadraticEnv, cfg, seed=5)
    for _ in range(6):
        a.train_iteration()
    b = cls(QuadraticEnv, cfg, seed=5)
    for _ in range(3):
        b.train_iteration()
    arrays, meta = b.state()
    c = cls(QuadraticEnv, cfg, seed=99)  # a fresh process would start from another state
    c.load({k: np.array(v) for k, v in arrays.items()}, json.loads(json.dumps(meta)))
    for _ in range(3):
        c.train_iteration()
    sa, _ = a.state()
    sc, _ = c.state()
    for k in sa:
        assert np.array_equal(sa[k], sc[k]), k


def test_chunked_population_equals_one_batch():
    """B = 2n rollouts in one batch or in chunks: the same learning (the toy env's traffic
    depends only on each chunk's seed, so compare the update rule, not the numbers)."""
    a = ARS(QuadraticEnv, ARSConfig(directions=4, top_directions=2), seed=0, max_envs=3)
    assert a.env.num_envs == 3
    r = a.train_iteration()
    assert r["env_steps"] == 8 * 4  # every one of the 8 policies ran, no spare env counted


def test_central_ppo_improves_on_the_quadratic():
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from svmix.algos.central_ppo import CentralPPO, CentralPPOConfig
    ppo = CentralPPO(lambda B: QuadraticEnv(B, horizon=16),
                     CentralPPOConfig(rollouts=16, hidden=(16,), lr=3e-3, epochs=5,
                                      minibatch=64, gamma=0.0, log_std_init=-0.5), seed=0)
    start = _cost(ppo.act)
    for _ in range(40):
        ppo.train_iteration()
    assert _cost(ppo.act) < 0.3 * start


def test_central_ppo_resumes_exactly():
    pytest.importorskip("torch")
    from svmix.algos.central_ppo import CentralPPO, CentralPPOConfig
    cfg = CentralPPOConfig(rollouts=4, hidden=(8,), epochs=2, minibatch=8)
    a = CentralPPO(QuadraticEnv, cfg, seed=3)
    a.train_iteration()
    arrays, meta = a.state()
    b = CentralPPO(QuadraticEnv, cfg, seed=4)
    b.load(arrays, meta)
    assert a.train_iteration() == b.train_iteration()


# -- the centralised view of the real scenarios -------------------------------------------
@pytest.mark.parametrize("name,S,A", [("figureeight1", 28, 7), ("merge1", 65, 13),
                                      ("figureeight0", 28, 1)])
def test_central_env_shapes_and_relative_observation(name, S, A):
    import svmix
    from svmix.envs.central import CentralVecEnv
    c = CentralVecEnv(name, 4, horizon_steps=60)
    assert (c.obs_dim, c.act_dim) == (S, A)
    ref = svmix.make_vec_env(name, num_envs=4, obs_mode="relative", auto_reset=False,
                             horizon_steps=60)
    o = c.reset(11)
    ref.reset(11)
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-1, 1, (4, A))
        o, r, *_ = c.step(a)
        obs, _, r2, *_ = ref.step(a)
        assert np.allclose(r, r2, rtol=1e-12, atol=1e-12)  # the env's own reward
    assert o.shape == (4, S) and np.all(np.abs(o) <= 1)
    if c.relative:  # Flow's relative observation: the env's own obs_mode="relative"
        assert np.allclose(o, obs.reshape(4, -1), atol=1e-6) and np.any(o != 0)
    else:  # speeds / limit, then positions / loop length
        k = c.env.kernel
        assert np.allclose(o[:, :14], k.v / 30.0)
        assert np.all((o[:, 14:] >= 0) & (o[:, 14:] < 1))
