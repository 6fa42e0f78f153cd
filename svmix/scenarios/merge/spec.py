"""The merge's ScenarioSpec: where its kernel, MDP pieces, SUMO network and parity measures
are. Each hook imports its implementation on first use."""

from __future__ import annotations

from ..base import ScenarioSpec

_NETWORK_FIELDS = ("main_inflow_edge_m", "pre_merge_m", "post_merge_m", "ramp_inflow_edge_m",
                   "ramp_m", "merge_angle_deg", "main_inflow_vph", "rl_fraction",
                   "ramp_inflow_vph", "main_depart_speed_mps", "ramp_depart_speed_mps",
                   "speed_dev", "initial_humans")


class MergeSpec(ScenarioSpec):
    family = "merge"
    on_sumo = True
    closed = False
    #: Flow's centralised merge env (WaveAttenuationMergePOEnv) observes five relative
    #: features of each RL slot
    central_observation = "agents_relative"
    #: SUMO speed mode Flow sets on the merge's vehicles: safe speed + right of way (1 | 8)
    sumo_speed_mode = 1 | 8

    def native_kernel(self, sc, num_envs, seed):
        from .kernel import MergeKernel
        return MergeKernel(sc, num_envs, seed)

    def fast_path(self, k):
        from .kernel import MergeKernel
        if type(k) is not MergeKernel or k.scenario.obs_mode != "paper":
            return None
        from .fast import MergeFast
        return MergeFast(k)

    def state_dim(self, sc):
        from ...envs.mdp import obs_dim
        return sc.num_agents * obs_dim(sc)

    def global_state(self, k, obs, feats):
        return obs.reshape(k.num_envs, -1)

    def sumo_network_params(self, sc):
        d = sc.to_dict()
        return {key: d[key] for key in _NETWORK_FIELDS}

    def write_sumo_network(self, sc, folder):
        from .sumo import write_network
        write_network(sc, folder)

    def sumo_vtype(self, sc):
        return sc.human, sc.speed_dev

    def sumo_road(self, sc):
        # SUMO's lengths: the main road passes the junction before the ramp joins
        from .road import MergeRoad
        from ...sumo.network import network_dir
        from .sumo import merge_point, ramp_length
        net = network_dir(sc) / "net.net.xml"
        return MergeRoad(sc, junction_m=merge_point(net) - sc.merge_x_m,
                         ramp_junction_m=ramp_length(net) - sc.ramp_length_m)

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
