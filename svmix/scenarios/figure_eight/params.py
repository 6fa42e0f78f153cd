"""Flow's figure eight (figureeight0/1/2): the frozen parameters of the family."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..base import FLOW_IDM, FLOW_JUNCTION_IDM, IDMParams, Scenario, _require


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


