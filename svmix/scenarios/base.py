"""What every benchmark family shares: the scenario dataclass's common fields, the driver
model's parameters, and the ScenarioSpec interface through which a family hands out its
kernel, MDP pieces, SUMO network and setup, render geometry and parity measures.

A family lives in its own package (svmix.scenarios.figure_eight, svmix.scenarios.merge): its
frozen parameter dataclass, a subclass of Scenario, names its spec in the class attribute
``spec``. Code outside the family asks the spec (``spec_of(scenario).native_kernel(...)``),
never which scenario it holds. Every hook imports its implementation on first use, so that
``import svmix`` stays light. The numbers come from Flow's code (its last commit) and SUMO 1.28.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar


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
    """Fields shared by every benchmark family. Subclasses set their own defaults and name
    their family's ScenarioSpec in ``spec``."""

    spec: ClassVar["ScenarioSpec"]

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
class RoadPicture:
    """How a family's road is drawn (ScenarioSpec.render_geometry): the view, the road's
    centre lines (each (K, 2) m, drawn a lane wide), marks (points, colour, width in points,
    line style), zones ((x, y, width, height) m, colour), the width a vehicle body is drawn,
    and whether RL vehicles beyond the controlled ones exist (a legend entry)."""

    xlim: tuple[float, float]
    ylim: tuple[float, float]
    figsize: tuple[float, float]
    axes: tuple[float, float, float, float]
    vehicle_width_m: float
    roads: list
    marks: list = field(default_factory=list)
    zones: list = field(default_factory=list)
    uncontrolled_rl: bool = False


class ScenarioSpec:
    """A benchmark family's pieces besides its parameters. A family subclasses this and
    overrides what it has; a hook it lacks raises a one-line NotImplementedError naming the
    family and the hook."""

    #: the family's name (the package under svmix.scenarios)
    family: str = "scenario"
    #: a closed network, a loop without inflows: every vehicle slot always holds a vehicle
    closed: bool = False
    #: the observation of Flow's centralised env of the family (svmix.envs.central):
    #: "all_vehicles" (every vehicle's speed and position along the loop) or
    #: "agents_relative" (five relative features of each RL slot); None: it has none
    central_observation: str | None = None
    #: whether the family runs on the SUMO backend (its sumo_* hooks are there)
    on_sumo: bool = False
    #: the SUMO speed mode Flow sets on the family's vehicles as they depart
    sumo_speed_mode: int = 1

    def _missing(self, hook: str):
        return NotImplementedError(f"the {self.family} benchmarks have no {hook}")

    # -- the native simulator --------------------------------------------------------------
    def native_kernel(self, sc: Scenario, num_envs: int, seed: int | None):
        """The native kernel of B = num_envs copies of sc (see svmix.sim.kernel.Kernel)."""
        raise self._missing("native kernel")

    def fast_path(self, k):
        """The compiled MDP of this kernel (observe / rewards / graphs / outputs), or None:
        the generic functions of svmix.envs.mdp then serve."""
        return None

    # -- the MDP ---------------------------------------------------------------------------
    def state_dim(self, sc: Scenario) -> int:
        """S, the length of the global state."""
        raise self._missing("global state")

    def global_state(self, k, obs, feats):
        """(B, S) float32 global state of kernel k, given its observations (B, N, d) and the
        vehicles' features (B, M, 3) when they are at hand."""
        raise self._missing("global state")

    # -- SUMO ------------------------------------------------------------------------------
    def sumo_network_params(self, sc: Scenario) -> dict[str, Any]:
        """The family's fields that shape its SUMO network and demand files (hashed into
        the cache key)."""
        raise self._missing("SUMO network")

    def write_sumo_network(self, sc: Scenario, folder) -> None:
        """Write the plain-XML network (and demand) for netconvert into folder."""
        raise self._missing("SUMO network")

    def sumo_vtype(self, sc: Scenario) -> tuple[IDMParams, float]:
        """(the IDM parameters of SUMO's human vType, its speedDev)."""
        raise self._missing("SUMO vehicle type")

    def sumo_road(self, sc: Scenario):
        """The road geometry of the SUMO kernel, measured on the built network."""
        raise self._missing("SUMO road")

    def sumo_setup(self, sim) -> None:
        """Prepare one SUMO simulation (svmix.sumo.sim.SumoSim) of this family: its road,
        network files, start positions and vehicle bookkeeping."""
        raise self._missing("SUMO setup")

    # -- pictures (svmix.render) ---------------------------------------------------------
    def render_geometry(self, kernel) -> RoadPicture:
        """How the road of this kernel is drawn."""
        raise self._missing("picture")

    def render_track(self, kernel, env: int):
        """A function of positions (M,) along each slot's route -> (M, 2) xy, for env."""
        raise self._missing("picture")

    # -- measures --------------------------------------------------------------------------
    @property
    def parity_keys(self) -> tuple[str, ...]:
        """The parity figures compared across backends, in table order."""
        raise self._missing("parity measures")

    def parity_episode(self, env, sc: Scenario, seed: int, act) -> dict[str, Any]:
        """Drive one reset episode of a one-env VecEnv with ``act(env) -> actions`` and
        return the family's parity figures (svmix parity)."""
        raise self._missing("parity measures")


def spec_of(sc: Scenario) -> ScenarioSpec:
    """The ScenarioSpec of a scenario's family (a one-line error for another object)."""
    spec = getattr(type(sc), "spec", None)
    if not isinstance(spec, ScenarioSpec):
        raise ValueError(f"{type(sc).__name__} is not a benchmark scenario: its class names no "
                         "ScenarioSpec (svmix.scenarios.base)")
    return spec
