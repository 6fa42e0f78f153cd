"""SumoKernel: the native kernel's (B, M) interface over B SUMO simulations.

libsumo runs one simulation per process. With B = 1 the simulation runs in this process; with
B > 1 each environment gets a worker process (multiprocessing, spawn, one pipe each) and all
workers step concurrently. Each `reset` reloads the simulation with `simulation.load`, seeded
from the kernel's random stream, so a kernel seed fixes every episode.
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np

from ..scenarios.base import Scenario, spec_of
from ..sim.kernel import Kernel, StepEvents

_FIELDS = ("x", "v", "alive", "is_rl", "leader", "follower", "gap", "xy", "agent_vehicle")


def _worker(conn, sc: Scenario) -> None:  # pragma: no cover - runs in a child process
    from .sim import SumoSim
    try:
        sim = SumoSim(sc)
        conn.send(("ok", None))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except EOFError:
            break
        try:
            if cmd == "reset":
                conn.send(("ok", sim.reset(arg)))
            elif cmd == "step":
                conn.send(("ok", sim.step(arg)))
            elif cmd == "close":
                sim.close()
                conn.send(("ok", None))
                break
        except Exception as exc:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
    conn.close()


class _Remote:
    """A SumoSim in a worker process."""

    def __init__(self, sc: Scenario):
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, sc), daemon=True)
        self.proc.start()
        child.close()
        self._get()

    def _get(self):
        try:
            status, val = self.conn.recv()
        except EOFError:
            raise RuntimeError("SUMO worker process died (exit code "
                               f"{self.proc.exitcode}); see its stderr") from None
        if status != "ok":
            raise RuntimeError(f"SUMO worker failed: {val}")
        return val

    def send(self, cmd, arg=None):
        self.conn.send((cmd, arg))

    def close(self):
        try:
            self.send("close")
            self._get()
        except (OSError, EOFError, RuntimeError):
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.terminate()


class SumoKernel(Kernel):
    def __init__(self, sc: Scenario, num_envs: int, seed: int | None = None):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.scenario = sc
        self.num_envs = B = int(num_envs)
        self.num_slots = M = sc.max_vehicles
        self.num_agents = N = sc.num_agents
        spec = spec_of(sc)
        self.road = spec.sumo_road(sc)  # the family's geometry, on SUMO's built network
        self.half_extent = self.road.half_extent
        self.seed(seed)
        if B == 1:
            from .sim import SumoSim
            self._local = SumoSim(sc)
            self._remote = []
        else:
            self._local = None
            self._remote = []
            try:
                for _ in range(B):
                    self._remote.append(_Remote(sc))
            except Exception:
                self.close()
                raise
        self.x = np.zeros((B, M))
        self.v = np.zeros((B, M))
        self.alive = np.zeros((B, M), bool)
        self.is_rl = np.zeros((B, M), bool)
        self.leader = np.full((B, M), -1)
        self.follower = np.full((B, M), -1)
        self.gap = np.full((B, M), np.inf)
        self.xy = np.zeros((B, M, 2))
        self.agent_vehicle = np.full((B, N), -1)
        self.time_s = np.zeros(B)
        self._fields = _FIELDS
        if not spec.closed:  # an open network's on_ramp, as in the native kernel
            self.on_ramp = np.zeros((B, M), bool)
            self._fields = _FIELDS + ("on_ramp",)
        self.reset()

    def _store(self, b: int, st: dict) -> None:
        for f in self._fields:
            getattr(self, f)[b] = st[f]
        self.time_s[b] = st["time_s"]

    def reset(self, envs: np.ndarray | None = None) -> None:
        e = np.ones(self.num_envs, bool) if envs is None else np.asarray(envs, bool)
        idx = np.flatnonzero(e)
        seeds = self.rng.integers(0, 2 ** 31 - 1, size=len(idx))
        if self._local is not None:
            if len(idx):
                self._store(0, self._local.reset(int(seeds[0])))
            return
        for b, s in zip(idx, seeds):
            self._remote[b].send("reset", int(s))
        for b in idx:
            self._store(b, self._remote[b]._get())

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        B = self.num_envs
        ev = np.zeros((B, 6))
        cmd = None if rl_accel is None else np.asarray(rl_accel, float).reshape(B, -1)
        if self._local is not None:
            st, e = self._local.step(None if cmd is None else cmd[0])
            self._store(0, st)
            ev[0] = e
        else:
            for b, r in enumerate(self._remote):
                r.send("step", None if cmd is None else cmd[b])
            for b, r in enumerate(self._remote):
                st, e = r._get()
                self._store(b, st)
                ev[b] = e
        return StepEvents(collided=ev[:, 0] > 0, rear_end=ev[:, 1] > 0, conflict=ev[:, 2] > 0,
                          inserted=ev[:, 3].astype(np.int64), exited=ev[:, 4].astype(np.int64),
                          waiting=ev[:, 5].astype(np.int64))

    def close(self) -> None:
        if getattr(self, "_local", None) is not None:
            self._local.close()
            self._local = None
        for r in getattr(self, "_remote", []):
            r.close()
        self._remote = []

    def __del__(self):  # pragma: no cover
        try:
            self.close()
        except Exception:
            pass
