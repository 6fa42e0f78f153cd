"""Native kernel for the on-ramp merge: an open single-lane road fed by inflows.

Ramp positions share the main road's axis (the ramp ends at the merge point). Who is ahead
of whom is the order along that axis restricted to the vehicles each one can see ("views"):
the main view holds the main-road vehicles plus the ramp vehicles that have committed to
merging (they have "registered" at the junction, and main-road drivers brake for them as for
a leader at their axis position); the ramp view holds the ramp.

Nobody overtakes inside a view (everybody keeps the failsafe behind its leader), so the order
of a view changes only when a vehicle enters it (an insertion at the back, a ramp vehicle
committing between the two main-view vehicles around it) or leaves it (an exit at the front,
a ramp vehicle joining the main road). The kernel keeps each view as a doubly linked list over
the slots and updates it at those events, instead of sorting every step; `_refresh()`
rebuilds the lists from the positions by sorting (for state written from outside), and gives
the same lists.

Layout and code: the state lives in a few env-major arrays (see merge_jit.py), with column
M a sentinel "no vehicle" (x = inf, v = 0, features 0) that every missing link points to,
exposed as (B, M) views; one compiled call (numba) steps every env through its substeps,
vehicle by vehicle, over the slots up to the highest one in use (slots are taken lowest
first), with the same formulas, operation for operation, as the NumPy kernel it replaced, so
results are the same bit for bit. Large batches split the envs over threads (threads.py);
envs are independent, so that changes no result. Human-driver noise is drawn with NumPy,
outside the compiled code.
"""

from __future__ import annotations

import math

import numpy as np

from .params import Merge
from . import kernel_jit as J
from ...sim import threads
from ...sim.kernel import Kernel, StepEvents
from .start import flow_merge_start
from .kernel_params import params
from .road import MergeRoad
from ...sim.traffic import InflowSchedule

def _view(arr: str, row: int) -> property:
    """A writable (B, M) view of one field of an env-major (B, fields, M + 1) array."""
    return property(lambda self: getattr(self, arr)[:, row, :self.num_slots])


class MergeKernel(Kernel):
    def __init__(self, sc: Merge, num_envs: int, seed: int | None = None):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.scenario = sc
        self.road = MergeRoad(sc)
        self.num_envs = B = num_envs
        self.num_slots = M = sc.vehicle_slots
        self.num_agents = N = sc.num_agents
        self.half_extent = self.road.half_extent
        self.seed(seed)
        self.inflow = InflowSchedule(sc.inflow_streams(), B)
        # Lanes overlap over the last lane_width / sin(angle) metres before the merge point.
        self.zone = sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
        self._zone_start = self.road.merge_x - self.zone
        self._prm = params(sc, self.road, self._zone_start)
        inf = self.inflow
        self._streams = np.stack([inf.period, inf.road, inf.is_rl, inf.depart_speed],
                                 axis=1).astype(np.float64)
        self._F = np.zeros((B, 4, M + 1))
        self._F[:, J.X, M] = np.inf
        self._F[:, J.GAP] = np.inf
        # int32 links: a quarter less memory traffic at large B (what bounds the step there)
        self._I = np.full((B, 8, M + 1), M, np.int32)
        self._I[:, J.AGENT] = -1
        self._Z = np.zeros((B, 4, M + 1), bool)
        self._xy = np.zeros((B, M + 1, 2))
        self._P = np.zeros((B, 4), np.int64)
        self._no_cmd = np.zeros((1, 1))
        self._no_noise = np.zeros((1, 1, 1))
        self.agent_vehicle = np.full((B, N), -1, np.int64)
        # SUMO's speedFactor: each vehicle's desired speed, drawn at reset for every vehicle
        # an episode can insert (in order of entry), so that a step draws nothing
        self._V0 = np.full((B, M + 1), sc.speed_limit_mps)
        horizon_s = sc.horizon_steps * sc.dt_s
        # Flow's initial humans, at rest where its "uniform" start puts them (they enter first)
        self._init = np.array([self.road.edge_position(edge, pos)
                               for edge, pos in flow_merge_start(sc)], np.float64).reshape(-1, 2)
        n_max = int(sum(np.floor(horizon_s / p + 1e-9) + 1 for p in self.inflow.period)) + 1
        n_max += len(self._init)
        self._SF = np.ones((B, n_max if sc.speed_dev > 0 else 1))
        self.time_s = np.zeros(B)
        self.entered = np.zeros(B, np.int64)
        self._split = threads.should_split(B, M)
        self.reset()

    # -- (B, M) views of the state --------------------------------------------------------
    x = _view("_F", J.X)
    v = _view("_F", J.V)
    wait_s = _view("_F", J.WAIT)
    gap = _view("_F", J.GAP)
    alive = _view("_Z", J.ALIVE)
    on_ramp = _view("_Z", J.RAMP)
    is_rl = _view("_Z", J.RL)
    committed = _view("_Z", J.COMM)
    entry = _view("_I", J.ENTRY)
    agent_of = _view("_I", J.AGENT)

    @property
    def desired_speed(self) -> np.ndarray:
        """(B, M) each vehicle's desired speed and speed cap (speed factor x limit)."""
        return self._V0[:, :self.num_slots]

    @property
    def leader(self) -> np.ndarray:
        lead = self._I[:, J.LEAD, :self.num_slots]
        return np.where(lead >= self.num_slots, -1, lead)

    @property
    def follower(self) -> np.ndarray:
        fol = self._I[:, J.FOL, :self.num_slots]
        return np.where(fol >= self.num_slots, -1, fol)

    @property
    def xy(self) -> np.ndarray:
        return self._xy[:, :self.num_slots]

    def _state(self) -> tuple:
        return (self._F, self._I, self._Z, self._xy, self._P, self.time_s, self.entered,
                self.agent_vehicle, self.inflow.inserted, self._streams, self._prm, self._V0,
                self._SF)

    # -- Kernel API ----------------------------------------------------------------------
    def reset(self, envs: np.ndarray | None = None) -> None:
        e = np.ones(self.num_envs, bool) if envs is None else np.asarray(envs, bool)
        if e.shape != (self.num_envs,):  # the compiled code does not check its bounds
            raise ValueError(f"envs has shape {e.shape}: expected (num_envs,) = "
                             f"({self.num_envs},) booleans")
        dev = self.scenario.speed_dev
        if dev > 0 and e.any():  # SUMO's default speed-factor distribution: normc(1, dev, 0.2, 2)
            f = self.rng.normal(1.0, dev, (int(e.sum()), self._SF.shape[1]))
            self._SF[e] = np.clip(f, 0.2, 2.0)
        J.reset_envs(np.ascontiguousarray(e), *self._state(), self._init)

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        sc = self.scenario
        if rl_accel is None:  # the RL vehicles drive as humans (the IDM baseline)
            cmd, has_cmd = self._no_cmd, False
        else:
            cmd, has_cmd = np.ascontiguousarray(rl_accel, np.float64), True
            if cmd.shape != (self.num_envs, self.num_agents):  # unchecked bounds below
                raise ValueError(f"rl_accel has shape {cmd.shape}: expected (num_envs, "
                                 f"num_agents) = ({self.num_envs}, {self.num_agents})")
        if sc.human_noise_std > 0:
            # one (B, M) draw per simulation step, as ever: the same stream
            noise = self.rng.standard_normal((sc.sim_substeps, self.num_envs, self.num_slots))
        else:
            noise = self._no_noise
        # fresh arrays each step (callers keep the events of earlier steps)
        evb = np.empty((3, self.num_envs), bool)
        evi = np.empty((3, self.num_envs), np.int64)
        args = (*self._state(), cmd, has_cmd, noise, sc.human_noise_std > 0, evb, evi)
        if self._split:
            threads.run_split(J.step_envs, self.num_envs, *args)
        else:
            J.step_envs(0, self.num_envs, *args)
        return StepEvents(evb[2], evb[0], evb[1], evi[0], evi[1], evi[2])

    # -- views (also used by tests on written-in states) ------------------------------------
    def _refresh(self) -> tuple[np.ndarray, np.ndarray]:
        """Rebuild the view lists from the positions (state written from outside), then
        recompute leaders, gaps, followers and positions; report collisions. (The lists
        follow the axis order; a committed ramp vehicle can be linked ahead of a main-road
        driver waiting at its line though still behind it on the axis, which a rebuild would
        undo: write states without such pairs.)"""
        J.rebuild_all(self._F, self._I, self._Z, self._P)
        res = self._update(decide=False)
        self._publish()
        return res

    def _decide_merge(self) -> None:
        """The merge decision, taken once per ramp driver, first come first served on the
        ramp. The ramp has the right of way (Flow's network as netconvert builds it): the
        front-most ramp driver that has not committed yet, once within its brake lookahead of
        the zone, commits unless the main-road driver it would pass (the front-most one
        behind its yield line, the start of the junction's main-road lane) can no longer
        stop there at the emergency deceleration, or it cannot keep the failsafe behind the
        main-view vehicle it would land behind. A driver that can no longer stop before the
        zone goes anyway (the only way a merge collision can happen). A committed driver is
        linked into the main view ahead of that main-road driver, who waits at its line, and
        stays committed until it has joined. Main-road drivers also stop at their line for
        an approaching ramp vehicle: see Merge.main_yield_gap_s. (merge_jit.decide, for
        every env.)"""
        J.decide_all(self._F, self._I, self._Z, self._P, self._prm)

    def _update(self, decide: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """[Take the merge decisions, then] recompute leaders and gaps from the view lists;
        report (rear-end, merge-conflict) collisions per env."""
        rear = np.zeros(self.num_envs, bool)
        conflict = np.zeros(self.num_envs, bool)
        J.update_all(self._F, self._I, self._Z, self._P, self._prm, decide, rear, conflict)
        return rear, conflict

    def _publish(self) -> None:
        """Followers and xy of the vehicles present (empty slots hold M / (0, 0))."""
        J.publish_all(self._F, self._I, self._Z, self._xy, self._P, self._prm)
