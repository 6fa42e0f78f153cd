"""Flow's on-ramp merge (merge0/1/2): the frozen parameters of the family."""

from __future__ import annotations

from dataclasses import dataclass

from ..base import SUMO_IDM, IDMParams, Scenario, _require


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
