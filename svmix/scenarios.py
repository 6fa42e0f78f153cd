"""The two benchmark scenarios of the paper, as frozen dataclasses in SI units.

Flow's `figureeight0/1/2` and `merge0/1/2` benchmarks, rebuilt because Flow no longer installs;
every number comes from Flow's code (its last commit) and SUMO 1.28. A scenario object is the
only thing the simulator, the MDP layer and the SUMO backend need to agree on; svmix.registry
freezes the benchmark versions built from these classes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any


def _require(ok: bool, name: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{name}={value!r} is invalid: must be {allowed}")


@dataclass(frozen=True)
class IDMParams:
    """Intelligent Driver Model parameters (Treiber et al.)."""

    v0_mps: float = 30.0  #: desired speed
    time_headway_s: float = 1.0  #: T
    accel_mps2: float = 1.0  #: a, maximum acceleration
    decel_mps2: float = 1.5  #: b, comfortable deceleration
    delta: float = 4.0  #: acceleration exponent
    min_gap_m: float = 2.0  #: s0, jam distance

    def __post_init__(self) -> None:
        for name in ("v0_mps", "time_headway_s", "accel_mps2", "decel_mps2", "delta"):
            _require(getattr(self, name) > 0, name, "> 0", getattr(self, name))
        _require(self.min_gap_m >= 0, "min_gap_m", ">= 0", self.min_gap_m)


#: Flow's IDMController defaults as used in the figure-eight benchmark.
FLOW_IDM = IDMParams()
#: SUMO's own IDM defaults, used by the merge benchmark's human drivers.
SUMO_IDM = IDMParams(accel_mps2=2.6, decel_mps2=4.5, min_gap_m=2.5)
#: SUMO's IDM with the figure eight's vType (Flow's defaults, decel 1.5): it drives the humans
#: on the crossing's internal lanes, where Flow's controller returns no action.
FLOW_JUNCTION_IDM = IDMParams(accel_mps2=2.6, decel_mps2=1.5, min_gap_m=2.5)


@dataclass(frozen=True)
class Scenario:
    """Fields shared by both scenarios. Subclasses set their own defaults."""

    vehicle_length_m: float = 5.0
    lane_width_m: float = 3.2  #: sets the size of the crossing / merge conflict zone
    dt_s: float = 0.1  #: seconds per action (one MDP step)
    sim_substeps: int = 1  #: simulation steps per action (Flow's sims_per_step)
    horizon_steps: int = 1500  #: L, MDP steps per episode
    speed_limit_mps: float = 30.0
    rl_accel_min_mps2: float = -3.0
    rl_accel_max_mps2: float = 3.0
    human: IDMParams = FLOW_IDM
    human_noise_std: float = 0.0  #: std of the IDM acceleration noise, scaled by sqrt(dt)
    emergency_decel_mps2: float = 9.0  #: failsafe braking limit (SUMO's emergency decel)
    desired_speed_mps: float = 20.0  #: v_d in eq. (2)
    penalty_coef: float = 0.0  #: alpha in eq. (2)
    desired_gap_m: float = 10.0  #: C2 of the distance penalty (front to front)
    comm_range_m: float = 100.0  #: V2V range for the graph G_t
    #: "paper" (v, x, y of ahead/self/behind), "relative" (Flow's) or, on the figure eight,
    #: "crossing" (the paper's plus v, x, y of the agent's foe at its next crossing)
    obs_mode: str = "paper"
    #: the version of the benchmark `name` these fields are (svmix.registry; 0: hand-built)
    version: int = 0
    #: "flow": Flow's reward of the benchmark. Figure eight (Flow's AccelEnv): the
    #: desired-velocity term alone. Merge (Flow's WaveAttenuationMergePOEnv): that term plus
    #: penalty_coef * sum over the controlled RL vehicles with a leader and v > 0 of
    #: min((h / v - headway_time_s) / headway_time_s, 0), h the bumper-to-bumper gap, the
    #: whole floored at 0. "distance": the paper's penalty form of eq. (2), the speed term
    #: minus penalty_coef * sum over all vehicles with a leader of max(desired_gap_m - the
    #: front-to-front distance, 0). Both are 0 on a collision
    reward: str = "flow"
    headway_time_s: float = 1.0  #: t_min of Flow's merge reward, the smallest good headway

    # -- validation ----------------------------------------------------------------------
    def __post_init__(self) -> None:
        positive = ("vehicle_length_m", "lane_width_m", "dt_s", "speed_limit_mps",
                    "emergency_decel_mps2", "desired_speed_mps", "desired_gap_m",
                    "comm_range_m")
        for name in positive:
            _require(getattr(self, name) > 0, name, "> 0", getattr(self, name))
        _require(isinstance(self.sim_substeps, int) and self.sim_substeps >= 1,
                 "sim_substeps", "an integer >= 1", self.sim_substeps)
        _require(isinstance(self.horizon_steps, int) and self.horizon_steps >= 1,
                 "horizon_steps", "an integer >= 1", self.horizon_steps)
        _require(self.rl_accel_min_mps2 < 0 < self.rl_accel_max_mps2, "rl_accel_min_mps2",
                 "< 0 < rl_accel_max_mps2", (self.rl_accel_min_mps2, self.rl_accel_max_mps2))
        _require(self.emergency_decel_mps2 >= -self.rl_accel_min_mps2, "emergency_decel_mps2",
                 f">= -rl_accel_min_mps2 = {-self.rl_accel_min_mps2}", self.emergency_decel_mps2)
        _require(self.human_noise_std >= 0, "human_noise_std", ">= 0", self.human_noise_std)
        _require(self.penalty_coef >= 0, "penalty_coef", ">= 0", self.penalty_coef)
        _require(self.reward in ("flow", "distance"), "reward", "one of 'flow', 'distance'",
                 self.reward)
        _require(self.headway_time_s > 0, "headway_time_s", "> 0", self.headway_time_s)
        _require(isinstance(self.version, int) and self.version >= 0, "version",
                 "an integer >= 0", self.version)
        _require(self.obs_mode in ("paper", "relative", "crossing"), "obs_mode",
                 "one of 'paper', 'relative', 'crossing'", self.obs_mode)
        if not isinstance(self.human, IDMParams):
            raise ValueError(f"human={self.human!r} is invalid: must be an IDMParams")

    @property
    def sim_dt_s(self) -> float:
        """Length of one simulation step."""
        return self.dt_s / self.sim_substeps

    @property
    def num_agents(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def max_vehicles(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for configs and hashing), with the scenario kind and preset name."""
        out = dataclasses.asdict(self)
        out["kind"] = type(self).__name__
        return out


@dataclass(frozen=True)
class FigureEight(Scenario):
    """Flow's figure eight: a closed loop of two 3/4 rings joined by two roads that cross.

    Route order (Flow edge names): bottom (0,-r) -> centre -> top (0,r) -> upper_ring ->
    right (r,0) -> centre -> left (-r,0) -> lower_ring -> bottom.

    The crossing is SUMO's own junction model under Flow's speed mode 1, as SUMO's source has
    it, because that is what Flow's benchmark ran on: a foe with any part on the foe internal
    lane is followed as a leader placed at its rear's distance to the crossing point; a car
    before the junction stops at its stop line for it (no deceleration limit), one on its
    internal lane gives way only to foes that entered earlier (in the same step: the faster;
    the higher index on a draw) and brakes at most at emergency_decel_mps2, so a fast
    near-simultaneous pair can collide. A driver held by a foe keeps its vType's IDM speeds
    (junction_human), as SUMO's adaptToJunctionLeader computes them. RL commands are capped
    as SUMO's safe speed caps them: at the RL vType's own IDM speed behind the leader.
    `rl_protected` (the default) holds RL commands at the junction like a human's; False lets
    them through. `rl_stops_dead_on_junction` (figureeight*-v2): a commanded RL car on its
    internal lane stops for a junction foe without a deceleration limit, as SUMO does for a
    vehicle under Flow's slowDown commands and speed mode 1 (bit 2, the deceleration limit,
    off), where a driver SUMO drives itself (a human on the internal lane) brakes at most at
    emergency_decel_mps2; v1 held RL cars to that limit too, and let a same-step pair
    collide where SUMO stops the slower one. Measured against SUMO in the README's parity
    section; svmix/sim/figure_eight_link_jit.py.
    """

    name: str = "figureeight"
    radius_m: float = 30.0
    num_vehicles: int = 14
    num_rl: int = 7
    human_noise_std: float = 0.2
    rl_protected: bool = True  #: RL commands are capped at the junction like human drivers
    #: a commanded RL car on its internal lane may stop for a junction foe within one step
    #: (SUMO under Flow's commands); False: at most emergency_decel_mps2 (figureeight*-v1)
    rl_stops_dead_on_junction: bool = False
    #: length of each crossing's internal lane in Flow's SUMO network (adds to the loop)
    junction_length_m: float = 9.4
    #: the short internal lanes where a straight meets a ring (4 of them; Flow's loop: 421.9 m)
    joint_length_m: float = 0.1
    #: SUMO's IDM with Flow's vType: drives a human whose front is on a crossing's internal
    #: lane (no noise), gives the speeds of a driver held by a junction foe, and caps the RL
    #: commands
    junction_human: IDMParams = FLOW_JUNCTION_IDM
    #: where the vehicles stand at reset, on both backends: "clear" (evenly spaced over the
    #: loop, shifted clear of the crossing) or "flow" (where Flow's last commit places them,
    #: its "uniform" start)
    start: str = "clear"

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.radius_m > 0, "radius_m", "> 0", self.radius_m)
        _require(self.reward == "distance" or self.penalty_coef == 0, "penalty_coef",
                 "0 with reward='flow' (Flow's figure-eight reward is the speed term alone; "
                 "reward='distance' adds the paper's penalty)", self.penalty_coef)
        _require(self.junction_length_m > 0, "junction_length_m",
                 "> 0 (the crossing's internal lanes)", self.junction_length_m)
        _require(self.joint_length_m >= 0, "joint_length_m", ">= 0", self.joint_length_m)
        _require(isinstance(self.rl_protected, bool), "rl_protected", "a bool",
                 self.rl_protected)
        _require(isinstance(self.rl_stops_dead_on_junction, bool),
                 "rl_stops_dead_on_junction", "a bool", self.rl_stops_dead_on_junction)
        _require(self.start in ("clear", "flow"), "start", "one of 'clear', 'flow'",
                 self.start)
        if not isinstance(self.junction_human, IDMParams):
            raise ValueError(f"junction_human={self.junction_human!r} is invalid: must be an "
                             "IDMParams")
        _require(isinstance(self.num_vehicles, int) and self.num_vehicles >= 1,
                 "num_vehicles", "an integer >= 1", self.num_vehicles)
        _require(isinstance(self.num_rl, int) and 0 <= self.num_rl <= self.num_vehicles,
                 "num_rl", f"an integer in [0, num_vehicles={self.num_vehicles}]", self.num_rl)
        spacing = self.loop_length_m / self.num_vehicles
        need = self.vehicle_length_m + self.human.min_gap_m
        _require(spacing >= need, "num_vehicles",
                 f"<= {int(self.loop_length_m // need)} so that vehicles fit on the "
                 f"{self.loop_length_m:.1f} m loop", self.num_vehicles)

    @property
    def ring_length_m(self) -> float:
        return 1.5 * math.pi * self.radius_m

    @property
    def straight_length_m(self) -> float:
        """One straight road through the crossing, its internal lane included."""
        return 2 * self.radius_m + self.junction_length_m

    @property
    def ring_edge_length_m(self) -> float:
        """One 3/4 ring with the joints at both of its ends."""
        return self.ring_length_m + 2 * self.joint_length_m

    @property
    def loop_length_m(self) -> float:
        return 2 * self.straight_length_m + 2 * self.ring_edge_length_m

    @property
    def num_agents(self) -> int:
        return self.num_rl

    @property
    def max_vehicles(self) -> int:
        return self.num_vehicles

    def rl_indices(self) -> list[int]:
        """Loop-order indices of the RL vehicles, spread evenly (figureeight1: 1, 3, ..., 13,
        i.e. human, RL, human, RL, ... as in Flow)."""
        m, n = self.num_vehicles, self.num_rl
        return [round((k + 1) * m / n) - 1 for k in range(n)] if n else []


#: The merge junction's internal lanes in Flow's merge network as netconvert builds it (SUMO
#: 1.28 and 1.8.0, merge1's 45 degrees and 3.2 m lanes; the net file's :center lanes): the
#: main road's (straight, the limit's speed) and the ramp's (a curve, its speed from its
#: radius).
MERGE_JUNCTION = {"main_m": 24.53, "ramp_m": 22.95, "ramp_speed_mps": 15.67}


@dataclass(frozen=True)
class Merge(Scenario):
    """Flow's on-ramp merge: a single-lane main road with one on-ramp joining at 45 degrees.

    Main road: inflow edge + pre-merge stretch up to the merge junction + post-merge stretch;
    vehicles leave at its end. On-ramp: inflow edge + ramp, joining at the merge point.

    The model is Flow's network as netconvert builds it and SUMO drives it:

    - the ramp has the right of way: main-road drivers yield (see `main_yield_gap_s`);
    - the merge junction has Flow's internal lanes (MERGE_JUNCTION): the main road runs
      24.53 m past its yield line before the ramp joins; the ramp ends in 22.95 m of curve
      limited to 15.67 m/s, which its drivers slow down for, as SUMO's IDM does for a lower
      speed limit ahead;
    - an entry is clear for the next vehicle where the vType's IDM would not brake from the
      depart speed, i.e. the gap to the entry's last vehicle, less minGap, is at least IDM's
      desired gap (SUMO's MSCFModel_IDM::insertionFollowSpeed);
    - SUMO's safe speed caps an RL command at the RL vType's IDM speed (speed mode 9),
      including the IDM approach of the stop a commanded main-road car makes when it yields
      to the ramp, as SUMO's safe speed includes a junction's stop (its vSafe).
    """

    name: str = "merge"
    main_inflow_edge_m: float = 100.0
    pre_merge_m: float = 500.0
    post_merge_m: float = 100.0
    ramp_inflow_edge_m: float = 100.0
    ramp_m: float = 100.0
    merge_angle_deg: float = 45.0
    main_inflow_vph: float = 2000.0  #: all main-road vehicles, RL included
    rl_fraction: float = 0.25  #: share of the main inflow that is RL
    ramp_inflow_vph: float = 100.0  #: human only
    main_depart_speed_mps: float = 10.0
    ramp_depart_speed_mps: float = 7.5
    agents: int = 13  #: N, controlled RL slots (first in, first out)
    vehicle_slots: int = 96  #: M, simulator slots; a vehicle with no free slot waits
    #: SUMO's speedDev: each vehicle's desired speed is the limit times a factor drawn from
    #: N(1, speed_dev) clipped to [0.2, 2] (capped at the limit); 0: every vehicle the same
    speed_dev: float = 0.1
    #: a main-road driver near the merge stops for the ramp vehicle nearest the merge when
    #: that one could arrive before the driver has cleared the merge point plus this time.
    #: SUMO's merging-link logic yields that early: 7 s with Flow's junction reproduces the
    #: Flow-faithful SUMO 1.28 replica of merge1 (U, speeds, flows; `svmix parity`)
    main_yield_gap_s: float = 7.0
    dt_s: float = 1.0
    sim_substeps: int = 2
    horizon_steps: int = 750
    rl_accel_min_mps2: float = -1.5
    rl_accel_max_mps2: float = 1.5
    human: IDMParams = SUMO_IDM
    human_noise_std: float = 0.0
    penalty_coef: float = 0.1
    #: humans on the road at reset, at rest, where Flow's "uniform" start puts them (Flow's
    #: merge benchmarks start with 5; sim/flow_start.flow_merge_start)
    initial_humans: int = 5
    #: the speed term of the reward also counts every vehicle waiting to enter as a vehicle
    #: at speed 0 (over M_t + W vehicles: V_d = v_d sqrt(M_t + W), cost sqrt(sum (v_d -
    #: v_i)^2 + W v_d^2)), so that holding vehicles out of the network does not raise it
    #: (the merge*-queue versions); False: Flow's term, over the vehicles in the network
    reward_counts_waiting: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(isinstance(self.reward_counts_waiting, bool), "reward_counts_waiting",
                 "true or false", self.reward_counts_waiting)
        _require(self.obs_mode != "crossing", "obs_mode",
                 "'paper' or 'relative' on the merge (it has no crossing)", self.obs_mode)
        most = min(self.vehicle_slots,
                   int((self.main_length_m + self.ramp_length_m) // self.vehicle_length_m))
        _require(isinstance(self.initial_humans, int) and not isinstance(self.initial_humans, bool)
                 and 0 <= self.initial_humans <= most, "initial_humans",
                 f"an integer in [0, {most}] (free slots, and room on the road)",
                 self.initial_humans)
        for name in ("main_inflow_edge_m", "pre_merge_m", "post_merge_m", "ramp_inflow_edge_m",
                     "ramp_m", "main_depart_speed_mps", "ramp_depart_speed_mps"):
            _require(getattr(self, name) > 0, name, "> 0", getattr(self, name))
        _require(0 < self.merge_angle_deg < 90, "merge_angle_deg", "in (0, 90)",
                 self.merge_angle_deg)
        _require(0 <= self.speed_dev <= 0.5, "speed_dev", "in [0, 0.5]", self.speed_dev)
        _require(self.main_yield_gap_s >= 0, "main_yield_gap_s", ">= 0", self.main_yield_gap_s)
        _require(0.0 <= self.rl_fraction <= 1.0, "rl_fraction", "in [0, 1]", self.rl_fraction)
        _require(self.main_inflow_vph >= 0, "main_inflow_vph", ">= 0", self.main_inflow_vph)
        _require(self.ramp_inflow_vph >= 0, "ramp_inflow_vph", ">= 0", self.ramp_inflow_vph)
        _require(isinstance(self.agents, int) and self.agents >= 1, "agents",
                 "an integer >= 1", self.agents)
        _require(isinstance(self.vehicle_slots, int) and self.vehicle_slots >= self.agents,
                 "vehicle_slots", f"an integer >= agents={self.agents}", self.vehicle_slots)
        for stream, rate, speed in (("main_inflow_vph", self.main_inflow_vph,
                                     self.main_depart_speed_mps),
                                    ("ramp_inflow_vph", self.ramp_inflow_vph,
                                     self.ramp_depart_speed_mps)):
            # A stream fits only if consecutive departures are at least one vehicle plus the
            # jam gap apart when they leave at the depart speed.
            cap = 3600.0 * speed / (self.vehicle_length_m + self.human.min_gap_m)
            _require(rate <= cap, stream,
                     f"<= {cap:.0f} veh/h (at {speed} m/s a {self.vehicle_length_m} m vehicle "
                     f"needs {self.vehicle_length_m + self.human.min_gap_m} m at the entry)",
                     rate)
        _require(self.speed_limit_mps >= max(self.main_depart_speed_mps,
                                             self.ramp_depart_speed_mps),
                 "speed_limit_mps", ">= the depart speeds", self.speed_limit_mps)

    @property
    def merge_x_m(self) -> float:
        """Main-road coordinate of the merge point."""
        return self.main_inflow_edge_m + self.pre_merge_m

    @property
    def main_length_m(self) -> float:
        return self.merge_x_m + self.post_merge_m

    @property
    def main_junction_m(self) -> float:
        """Main road between the yield line (the pre-merge edge's end) and the merge point."""
        return MERGE_JUNCTION["main_m"]

    @property
    def ramp_junction_m(self) -> float:
        """The ramp's last stretch, inside the junction (after its two edges)."""
        return MERGE_JUNCTION["ramp_m"]

    @property
    def ramp_junction_speed_mps(self) -> float:
        """Speed limit on the ramp's junction lane."""
        return MERGE_JUNCTION["ramp_speed_mps"]

    @property
    def ramp_length_m(self) -> float:
        return self.ramp_inflow_edge_m + self.ramp_m

    @property
    def num_agents(self) -> int:
        return self.agents

    @property
    def max_vehicles(self) -> int:
        return self.vehicle_slots

    def inflow_streams(self) -> list[tuple[str, float, bool, float]]:
        """(road, veh/h, is_rl, depart speed) per stream, as SUMO flows."""
        main_rl = self.main_inflow_vph * self.rl_fraction
        streams = [("main", self.main_inflow_vph - main_rl, False, self.main_depart_speed_mps),
                   ("main", main_rl, True, self.main_depart_speed_mps),
                   ("ramp", self.ramp_inflow_vph, False, self.ramp_depart_speed_mps)]
        return [s for s in streams if s[1] > 0]
