"""One SUMO simulation of one environment, driven through libsumo.

libsumo holds one simulation per process, so a `SumoSim` lives either in the main process
(B = 1) or in a worker process (svmix.sumo.kernel's pool). It speaks plain NumPy: `reset`
and `step` return the env's state arrays (one row of the kernel's (B, M) arrays) and events.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np

from ..scenarios.base import Scenario, spec_of
from ..sim.traffic import assign_agents
from . import network

# SUMO speed-mode bits (TraCI "speed mode", 0xb3): 1 safe speed, 2 max accel, 4 max decel,
# 8 right of way at intersections, 16 brake hard for red lights, 32 disregard right of way
# *within* intersections (0 = still brake for foes already inside).
_SPEED, _LANE, _POS = 0x40, 0x51, 0x56  # TraCI variable ids: speed, lane id, lane position
_SUBSCRIBED = (_SPEED, _LANE, _POS)

# Flow's speed modes (set on every vehicle as it departs) are the family's: its
# ScenarioSpec.sumo_speed_mode
_FLOW_COMMAND_S = 1e-3  # Flow applies every acceleration as slowDown(id, v + a dt, 1 ms)


def _sumo_args(net: str, routes: str, sc: Scenario, seed: int) -> list[str]:
    return ["-n", net, "-r", routes,
            "--step-length", repr(sc.sim_dt_s),
            "--seed", str(int(seed)),
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--collision.mingap-factor", "0",  # a collision is a physical overlap
            "--time-to-teleport", "-1",  # nobody jumps ahead; a blocked driver stays put
            "--default.carfollowmodel", "IDM",
            "--no-step-log", "true", "--no-warnings", "true",
            "--duration-log.disable", "true",
            "--begin", "0"]


class SumoSim:
    """A single environment on SUMO. `state()` gives the kernel's per-env arrays."""

    def __init__(self, sc: Scenario):
        from .client import client
        client()  # fails here, loudly, if the extra is missing
        self.sc = sc
        self.M = sc.max_vehicles
        self.N = sc.num_agents
        self._started = False
        spec = spec_of(sc)
        # a closed loop keeps its vehicles (fixed ids, an RL mask, a fixed leader order);
        # an open network's vehicles depart from flows and arrive at its end
        self.closed = spec.closed
        self.speed_mode = spec.sumo_speed_mode
        self.noise_rng = np.random.default_rng(0)
        spec.sumo_setup(self)  # the family's road, network files, starts and bookkeeping

    # -- setup ----------------------------------------------------------------------------
    # -- episode --------------------------------------------------------------------------
    def reset(self, seed: int) -> dict:
        from .client import client
        ls = client()
        args = _sumo_args(self.net, self.routes, self.sc, seed)
        self.noise_rng = np.random.default_rng(seed)
        os.environ.setdefault("SUMO_HOME", network.sumo_home())  # its XML schemas, offline
        # TraCI prints its connection retries on stdout: keep stdout for results (--json)
        with contextlib.redirect_stdout(sys.stderr):
            if not self._started:
                ls.start([network.sumo_binary("sumo")] + args)
                self._started = True
            else:
                # libsumo.simulation.load; TraCI has it at the top level
                (ls.simulation.load if hasattr(ls.simulation, "load") else ls.load)(args)
        self.M = self.sc.max_vehicles
        self.slot_of: dict[str, int] = {}
        self.id_of = [None] * self.M
        self.alive = np.zeros(self.M, bool)
        self.is_rl = np.zeros(self.M, bool)
        self.agent_vehicle = np.full(self.N, -1)
        self.agent_of = np.full(self.M, -1)
        self.entry = np.zeros(self.M, np.int64)
        self.entered = 0
        self.overflow = 0
        self.flow_departed = 0
        # One step inserts the vehicles due at t = 0 (SUMO inserts after moving), so the
        # episode starts with them in place; its clock starts here.
        ls.simulationStep()
        self.t0 = ls.simulation.getTime()
        self._bookkeep(ls.simulation.getDepartedIDList(), ls.simulation.getArrivedIDList())
        if not self.closed:
            self._assign()
        self._read()
        return self.state()

    def _bookkeep(self, departed, arrived) -> tuple[int, int]:
        from .client import client
        ls = client()
        n_in = n_out = 0
        for vid in arrived:
            m = self.slot_of.pop(vid, None)
            if m is None:
                continue
            n_out += 1
            self.alive[m] = False
            self.is_rl[m] = False
            if self.agent_of[m] >= 0:
                self.agent_vehicle[self.agent_of[m]] = -1
            self.agent_of[m] = -1
            self.id_of[m] = None
        for vid in departed:
            n_in += 1
            self.flow_departed += not vid.startswith("init_")
            if self.closed:
                m = int(vid[3:])
            else:
                free = np.flatnonzero(~self.alive)
                if not len(free):  # more vehicles than slots: SUMO drives it, svmix can't see it
                    self.overflow += 1
                    continue
                m = int(free[0])
            self.slot_of[vid] = m
            self.id_of[m] = vid
            self.alive[m] = True
            self.is_rl[m] = self.rl_mask[m] if self.closed else vid.startswith("main_rl")
            self.agent_of[m] = -1
            self.entry[m] = self.entered
            self.entered += 1
            ls.vehicle.setSpeedMode(vid, self.speed_mode)
            ls.vehicle.subscribe(vid, _SUBSCRIBED)
        if self.closed and departed:
            self.agent_vehicle[:] = self.rl_cols
            self.agent_of[self.rl_cols] = np.arange(self.N)
        return n_in, n_out

    def _assign(self) -> None:
        av, ao = self.agent_vehicle[None], self.agent_of[None]
        assign_agents(av, ao, (self.alive & self.is_rl & (self.agent_of < 0))[None],
                      self.entry[None])

    def _read(self) -> None:
        from .client import client
        ls = client()
        M = self.M
        x = np.zeros(M)
        v = np.zeros(M)
        ramp = np.zeros(M, bool)
        res = ls.vehicle.getAllSubscriptionResults()
        for vid, m in self.slot_of.items():
            r = res[vid]
            lane = r[_LANE]
            v[m] = r[_SPEED]
            x[m] = self.offset.get(lane, 0.0) + r[_POS]
            if not self.closed:
                ramp[m] = lane in self.ramp_lanes
        L = self.sc.vehicle_length_m
        if self.closed:
            x = np.mod(x * self.scale, self.road.length)
            self.x, self.v = x, v
            self.gap = np.mod(x[self.leader] - x, self.road.length) - L if M > 1 \
                else np.full(M, np.inf)
            self.lead, self.follow = self.leader, self.follower
            self.xy = self.road.xy(x)
            self.on_ramp = ramp
            return
        alive = self.alive
        x = np.where(alive, x, 1e6)
        v = np.where(alive, v, 0.0)
        lead = np.full(M, -1)
        follow = np.full(M, -1)
        order = np.argsort(x, kind="stable")
        main_ids = [m for m in order if alive[m] and not ramp[m]]
        ramp_ids = [m for m in order if alive[m] and ramp[m]]
        for view in (main_ids, ramp_ids):
            for a, b in zip(view[:-1], view[1:]):
                lead[a] = b
                follow[b] = a
        # A ramp driver with nobody ahead on the ramp, inside the merge zone, follows the
        # first main-road vehicle past it.
        for m in ramp_ids:
            if lead[m] < 0 and x[m] >= self.zone_start:
                ahead = [k for k in main_ids if x[k] > x[m]]
                if ahead:
                    lead[m] = ahead[0]
        self.x, self.v, self.on_ramp = x, v, ramp
        self.lead, self.follow = lead, follow
        self.gap = np.where(lead >= 0, x[np.maximum(lead, 0)] - L - x, np.inf)
        self.xy = self.road.xy(np.where(alive, x, 0.0), ramp)

    def state(self) -> dict:
        from .client import client
        ls = client()
        extra = {} if self.closed else {"on_ramp": self.on_ramp & self.alive}
        return {**extra, "x": self.x, "v": self.v, "alive": self.alive.copy(), "is_rl": self.is_rl.copy(),
                "leader": np.where(self.alive, self.lead, -1),
                "follower": np.where(self.alive, self.follow, -1),
                "gap": np.where(self.alive, self.gap, np.inf), "xy": self.xy,
                "agent_vehicle": self.agent_vehicle.copy(),
                "time_s": ls.simulation.getTime() - self.t0}

    # -- step -----------------------------------------------------------------------------
    def _flow_idm(self, vid: str, v: float, dt: float) -> float:
        """Flow's IDMController: its figure-eight parameters, headway = SUMO's leader distance
        plus the 2.5 m minGap, no interaction term without a leader, noise sqrt(dt) N(0,
        std^2)."""
        from .client import client
        ls = client()
        p = self.sc.human
        lead = ls.vehicle.getLeader(vid, 2000.0)
        acc = p.accel_mps2 * (1.0 - (v / p.v0_mps) ** p.delta)
        if lead and lead[0]:
            h = max(lead[1] + self.sc.junction_human.min_gap_m, 1e-3)
            v_l = ls.vehicle.getSpeed(lead[0])
            s_star = p.min_gap_m + max(0.0, v * p.time_headway_s + v * (v - v_l)
                                       / (2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2)))
            acc -= p.accel_mps2 * (s_star / h) ** 2
        if self.sc.human_noise_std > 0:
            acc += math.sqrt(dt) * self.noise_rng.normal(0.0, self.sc.human_noise_std)
        return acc

    def _command(self, accel: np.ndarray | None, dt: float) -> None:
        """Flow's controllers: RL commands and (figure eight) the Python IDM of the humans,
        each as slowDown(v + a dt, 1 ms); humans on internal lanes get no action (SUMO's own
        IDM drives them there), the merge's humans are SUMO's IDM throughout."""
        from .client import client
        ls = client()
        res = ls.vehicle.getAllSubscriptionResults()
        for m in range(self.M):
            vid = self.id_of[m]
            if vid is None:
                continue
            v = res[vid][_SPEED]
            j = self.agent_of[m]
            if accel is not None and j >= 0 and np.isfinite(accel[j]):
                a = float(accel[j])
            elif self.closed and not res[vid][_LANE].startswith(":"):
                a = self._flow_idm(vid, v, dt)
            else:
                continue
            ls.vehicle.slowDown(vid, max(v + a * dt, 0.0), _FLOW_COMMAND_S)

    def step(self, accel: np.ndarray | None) -> tuple[dict, tuple]:
        """accel (N,) clipped commands of the agent slots, or None (everyone on IDM)."""
        from .client import client
        ls = client()
        sc = self.sc
        rear = conflict = False
        n_in = n_out = 0
        if accel is not None:
            accel = np.clip(np.asarray(accel, float), sc.rl_accel_min_mps2,
                            sc.rl_accel_max_mps2)
        for _ in range(sc.sim_substeps):
            self._command(accel, sc.sim_dt_s)
            ls.simulationStep()
            if hasattr(ls.simulation, "getCollisions"):
                for c in ls.simulation.getCollisions():
                    lane = c.lane or ""
                    if c.type == "junction" or lane.startswith(":"):
                        conflict = True
                    else:
                        rear = True
            else:  # TraCI before 1.11: the colliding vehicles, by the lane they are on
                for vid in ls.simulation.getCollidingVehiclesIDList():
                    if ls.vehicle.getLaneID(vid).startswith(":"):
                        conflict = True
                    else:
                        rear = True
            if ls.simulation.getStartingTeleportNumber() > 0:  # Flow: a collision
                conflict = True
            i, o = self._bookkeep(ls.simulation.getDepartedIDList(),
                                  ls.simulation.getArrivedIDList())
            n_in += i
            n_out += o
        if not self.closed:
            self._assign()
        self._read()
        if self.closed:
            waiting = 0
        elif hasattr(ls.simulation, "getPendingVehicles"):
            waiting = len(ls.simulation.getPendingVehicles())
        else:  # TraCI 1.8: the flows' vehicles due so far that have not departed
            t = ls.simulation.getTime() - self.t0 + self.sc.sim_dt_s
            due = sum(int(math.floor(t * vph / 3600.0 + 1e-9)) + 1
                      for _, vph, _, _ in self.sc.inflow_streams())
            waiting = max(due - self.flow_departed, 0)
        return self.state(), (rear or conflict, rear, conflict, n_in, n_out, waiting)

    def close(self) -> None:
        if self._started:
            from .client import client
            ls = client()
            ls.close()
            self._started = False
