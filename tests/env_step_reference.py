"""Records what VecEnv returns over scripted runs, compactly, for test_env_step_equivalence.

Each run drives one scenario with random actions (Gaussian, wider than the action bounds, so
that commands get clipped and vehicles collide; some steps pass None, (B, N, 1) arrays,
float32 arrays or nested lists), with a short horizon so that episodes end and auto-reset,
partial resets and seeded resets in between. Everything returned is kept until the run ends
and only then fingerprinted, so that a buffer reused by a later step would show up.

Per run the fixture holds: the scalar outputs of every step in full (reward, terminated,
truncated, mean speed, episode entries, ...), compared with np.array_equal; and for all
arrays (obs, state, mask, graphs, final_obs, ...) a per-step digest of every entry's key,
dtype, shape, writeable flag and bytes, with one digest per key over the run (which one
differs). Also the messages of the errors for bad actions, and a draw of the kernel's random
stream at the end (the same draws, in the same order, before it).

Regenerate (only on purpose, with the code whose outputs are the reference):
    python tests/env_step_reference.py tests/fixtures/env_step_reference.npz
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

#: (run name, benchmark, num_envs, variant fields): short horizons so that episodes end by
#: the horizon too; the merge runs were recorded with the distance reward; "unprotected" lets RL commands through the crossing, so that random
#: actions cause crossing collisions there as well.
RUNS = [
    ("fe1_b1", "figureeight1-v1", 1, {"horizon_steps": 70}),
    ("fe1_b3", "figureeight1-v1", 3, {"horizon_steps": 70}),
    ("fe2_b1", "figureeight2-v1", 1, {"horizon_steps": 90}),
    ("fe2_b3_unprotected", "figureeight2-v1", 3, {"horizon_steps": 400, "rl_protected": False}),
    ("fe1_b3_unprotected", "figureeight1-v1", 3, {"horizon_steps": 300, "rl_protected": False}),
    ("m1_b1", "merge1-v1", 1, {"horizon_steps": 100}),
    ("m1_b3", "merge1-v1", 3, {"horizon_steps": 100}),
    ("m2_b1", "merge2", 1, {"horizon_steps": 110, "reward": "distance"}),
    ("m2_b3", "merge2", 3, {"horizon_steps": 110, "reward": "distance"}),
]
STEPS = 600
SCALAR_KEYS = ("reward", "terminated", "truncated", "info.mean_speed", "info.num_vehicles",
               "info.collided", "info.t", "info.episode_utility", "info.episode_length",
               "info.episode_mean_speed", "info.reward_terms.speed",
               "info.reward_terms.headway_penalty", "info.inserted", "info.exited",
               "info.waiting", "info.rear_end", "info.conflict")


def flatten(prefix: str, d: dict, out: dict) -> None:
    for key in sorted(d):
        val = d[key]
        if isinstance(val, dict):
            flatten(f"{prefix}{key}.", val, out)
        else:
            out[prefix + key] = val


def fingerprint(name: str, a) -> bytes:
    """Digest of one returned entry: its key, type, dtype, shape, writeable flag, bytes."""
    h = hashlib.blake2b(digest_size=8)
    h.update(name.encode())
    h.update(type(a).__name__.encode())
    if isinstance(a, np.ndarray):
        h.update(f"{a.dtype.str}{a.shape}{a.flags.writeable}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    else:
        h.update(repr(a).encode())
    return h.digest()


def _actions(rng, env, step):
    B, N = env.num_envs, env.num_agents
    a = rng.normal(0.0, 4.0, (B, N))
    kind = step % 23
    if kind == 5:
        return None
    if kind == 7:
        return a[..., None]
    if kind == 11:
        return a.astype(np.float32)
    if kind == 13:
        return a.tolist()
    return a


def bad_action_messages(env) -> list[str]:
    """The error messages of VecEnv.step (and the kernel's step) for bad actions."""
    B, N = env.num_envs, env.num_agents
    bad = [np.zeros((B, N + 1)), np.zeros((B + 1, N)), np.zeros((B, N, 2)), np.zeros(N),
           "fast", object(), [[1.0, "x"]], np.full((B, N), np.nan), np.full((B, N), -np.inf),
           np.where(np.arange(B * N).reshape(B, N) == B * N - 1, np.inf, 0.0),
           np.array([[1 + 2j] * N] * B), np.zeros((B, N), dtype=object)]
    msgs = []
    for a in bad:
        try:
            env.step(a)
            msgs.append("no error")
        except Exception as e:  # noqa: BLE001 - the type and message are what is pinned
            msgs.append(f"{type(e).__name__}: {e}")
    for a in (np.zeros((B, N + 1)), np.zeros(N)):
        try:
            env.kernel.step(a)
            msgs.append("no error")
        except Exception as e:  # noqa: BLE001
            msgs.append(f"{type(e).__name__}: {e}")
    return msgs


def record_run(preset: str, num_envs: int, overrides: dict, steps: int = STEPS,
               fused: bool = True) -> dict:
    """Run one scripted episode sequence; returns the arrays the fixture stores.
    fused=False takes VecEnv's step of separate calls (large batches, other backends)."""
    import svmix
    env = svmix.make_vec_env(preset, num_envs=num_envs, seed=7, **overrides)
    rng = np.random.default_rng(11)
    returned = []  # every step's outputs, kept (and checked) until the end
    no_auto = svmix.make_vec_env(preset, num_envs=num_envs, seed=3, auto_reset=False,
                                 **overrides)
    if not fused and hasattr(env, "_fused"):
        env._fused = no_auto._fused = None
    returned.append({"reset": no_auto.reset(seed=5)})
    env.reset(seed=0)
    msgs = bad_action_messages(env)
    returned.append({"reset": env.reset(seed=1)})
    for step in range(steps):
        obs, state, reward, term, trunc, info = env.step(_actions(rng, env, step))
        out = {"obs": obs, "state": state, "reward": reward, "terminated": term,
               "truncated": trunc}
        flatten("info.", info, out)
        returned.append(out)
        if step == 97:
            returned.append({"reset": env.reset(envs=np.arange(num_envs) % 2 == 0)})
        if step == 180:
            returned.append({"reset": env.reset(seed=2)})
        # the env without auto-reset: steps until every env has ended, then a full reset
        if no_auto.needs_reset:
            returned.append({"reset": no_auto.reset()})
        o = no_auto.step(_actions(rng, no_auto, step))
        out = {"obs": o[0], "state": o[1], "reward": o[2], "terminated": o[3],
               "truncated": o[4]}
        flatten("info.", o[5], out)
        returned.append({f"noauto.{k}": v for k, v in out.items()})
    draw = np.array([env.kernel.rng.random(), no_auto.kernel.rng.random()])
    return summarise(returned, msgs, draw)


def summarise(returned: list[dict], msgs: list[str], draw: np.ndarray) -> dict:
    per_key: dict[str, hashlib.blake2b] = {}
    step_digests = []
    scalars: dict[str, list] = {}
    for out in returned:
        flat = {}
        for k, v in out.items():
            if isinstance(v, tuple):  # reset's (obs, state, mask)
                for i, x in enumerate(v):
                    flat[f"{k}.{i}"] = x
            else:
                flat[k] = v
        h = hashlib.blake2b(digest_size=8)
        h.update(",".join(sorted(flat)).encode())
        for k in sorted(flat):
            d = fingerprint(k, flat[k])
            h.update(d)
            per_key.setdefault(k, hashlib.blake2b(digest_size=8)).update(d)
            base = k.removeprefix("noauto.")
            if base in SCALAR_KEYS and k == base:
                scalars.setdefault(k, []).append(np.asarray(flat[k]))
        step_digests.append(np.frombuffer(h.digest(), np.uint64)[0])
    rec = {"step_digests": np.array(step_digests, np.uint64),
           "key_names": np.array(sorted(per_key)),
           "key_digests": np.array([np.frombuffer(per_key[k].digest(), np.uint64)[0]
                                    for k in sorted(per_key)], np.uint64),
           "messages": np.array(msgs), "draw": draw}
    for k, vals in scalars.items():
        rec[f"scalar.{k}"] = np.stack(vals)
    return rec


def record_all() -> dict[str, np.ndarray]:
    arrays = {}
    for name, preset, B, over in RUNS:
        for k, v in record_run(preset, B, over).items():
            arrays[f"{name}/{k}"] = v
    return arrays


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **record_all())
