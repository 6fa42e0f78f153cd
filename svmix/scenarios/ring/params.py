"""Flow's ring (Wu et al., Flow's WaveAttenuationPOEnv; the Sugiyama et al. 2008 experiment):
the frozen parameters of the family."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..base import FLOW_IDM, IDMParams, Scenario, _require


@dataclass(frozen=True)
class Ring(Scenario):
    """A single-lane ring road of `length_m` with `num_vehicles` vehicles, `num_rl` of them RL.

    Flow's ring benchmark (examples/exp_configs/rl/singleagent/singleagent_ring.py, as
    facts): 21 humans driven by Flow's IDM controller with acceleration noise 0.2 (its
    ``noise``, scaled by sqrt(dt)) and one RL car whose accelerations are bounded by
    1 m/s² each way; steps of 0.1 s; 750 warm-up steps, in which the RL car drives as the
    humans do, before the 3,000 steps of an episode. Flow trains on ring lengths drawn
    from 220–270 m; this benchmark fixes the 230 m of the Sugiyama experiment (22 vehicles
    on a 230 m circuit). Every vehicle starts at rest, evenly spaced.

    The reward is svmix's (Flow's desired-velocity term, as on the figure eight), not
    WaveAttenuationPOEnv's (4 mean(v) / 20 minus 4 mean |a| of the RL car). Native only:
    there is no SUMO network for it.
    """

    length_m: float = 230.0
    num_vehicles: int = 22
    num_rl: int = 1
    warmup_steps: int = 750  #: steps driven by IDM for everyone before an episode starts
    human: IDMParams = FLOW_IDM
    human_noise_std: float = 0.2
    rl_accel_min_mps2: float = -1.0
    rl_accel_max_mps2: float = 1.0
    emergency_decel_mps2: float = 9.0
    horizon_steps: int = 3000
    desired_speed_mps: float = 10.0  #: Flow's target velocity of its ring examples
    obs_mode: str = "paper"
    name: str = "ring"

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.length_m > 0, "length_m", "> 0", self.length_m)
        _require(isinstance(self.num_vehicles, int) and self.num_vehicles >= 2,
                 "num_vehicles", "an integer >= 2", self.num_vehicles)
        _require(isinstance(self.num_rl, int) and 0 <= self.num_rl <= self.num_vehicles,
                 "num_rl", f"an integer in [0, num_vehicles = {self.num_vehicles}]", self.num_rl)
        _require(self.length_m >= self.num_vehicles * self.vehicle_length_m, "length_m",
                 f">= num_vehicles * vehicle_length_m = "
                 f"{self.num_vehicles * self.vehicle_length_m}", self.length_m)
        _require(isinstance(self.warmup_steps, int) and self.warmup_steps >= 0,
                 "warmup_steps", "an integer >= 0", self.warmup_steps)
        _require(self.obs_mode in ("paper", "relative"), "obs_mode",
                 "one of 'paper', 'relative' (the ring has no crossing)", self.obs_mode)
        _require(self.penalty_coef == 0, "penalty_coef", "0 on the ring (its reward is the "
                 "desired-velocity term alone)", self.penalty_coef)

    @property
    def radius_m(self) -> float:
        return self.length_m / (2.0 * math.pi)

    @property
    def num_agents(self) -> int:
        return self.num_rl

    @property
    def max_vehicles(self) -> int:
        return self.num_vehicles

    def rl_indices(self) -> list[int]:
        """Ring-order indices of the RL vehicles, spread evenly (ring0: the last one)."""
        m, n = self.num_vehicles, self.num_rl
        return [round((k + 1) * m / n) - 1 for k in range(n)] if n else []
