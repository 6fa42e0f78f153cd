"""The figure eight's ScenarioSpec: where its kernel, MDP pieces, SUMO network and parity
measures are. Each hook imports its implementation on first use."""

from __future__ import annotations

from ..base import ScenarioSpec


class FigureEightSpec(ScenarioSpec):
    family = "figure_eight"
    on_sumo = True
    closed = True
    #: Flow's centralised env on the figure eight (AccelEnv) observes every vehicle's speed
    #: and position along the loop
    central_observation = "all_vehicles"
    #: SUMO speed mode Flow sets on the figure eight's vehicles, humans and RL:
    #: "obey_safe_speed" (1)
    sumo_speed_mode = 1

    def native_kernel(self, sc, num_envs, seed):
        from .kernel import FigureEightKernel
        return FigureEightKernel(sc, num_envs, seed)

    def fast_path(self, k):
        from .kernel import FigureEightKernel
        if type(k) is not FigureEightKernel or k.scenario.obs_mode not in ("paper", "crossing") \
                or k.num_slots <= 1:
            return None
        from .fast import FigureEightCrossingFast, FigureEightFast
        return FigureEightFast(k) if k.scenario.obs_mode == "paper" else \
            FigureEightCrossingFast(k)

    def state_dim(self, sc):
        return 3 * sc.num_vehicles

    def global_state(self, k, obs, feats):
        from ...envs.mdp import vehicles_state
        return vehicles_state(k, feats)

    def sumo_network_params(self, sc):
        d = sc.to_dict()
        return {"radius_m": sc.radius_m, "num_vehicles": sc.num_vehicles,
                "junction_length_m": sc.junction_length_m,
                "junction_human": d["junction_human"]}

    def write_sumo_network(self, sc, folder):
        from .sumo import write_network
        write_network(sc, folder)

    def sumo_vtype(self, sc):
        return sc.junction_human, 0.1  # Flow's SumoCarFollowingParams speedDev

    def sumo_road(self, sc):
        from .road import FigureEightRoad
        return FigureEightRoad(sc)

    def sumo_setup(self, sim):
        from .sumo import setup
        setup(sim)

    def render_geometry(self, kernel):
        from .render import geometry
        return geometry(kernel)

    def render_track(self, kernel, env):
        from .render import track
        return track(kernel, env)

    @property
    def parity_keys(self):
        from .parity import KEYS
        return KEYS

    def parity_episode(self, env, sc, seed, act):
        from .parity import episode
        return episode(env, sc, act)
