"""The ring's ScenarioSpec: native only (no SUMO network), a closed loop."""

from __future__ import annotations

from ..base import ScenarioSpec


class RingSpec(ScenarioSpec):
    family = "ring"
    closed = True
    #: Flow's centralised ring env (WaveAttenuationEnv) observes every vehicle's speed and
    #: position along the loop
    central_observation = "all_vehicles"

    def native_kernel(self, sc, num_envs, seed):
        from .kernel import RingKernel
        return RingKernel(sc, num_envs, seed)

    def state_dim(self, sc):
        return 3 * sc.num_vehicles

    def global_state(self, k, obs, feats):
        from ...envs.mdp import vehicles_state
        return vehicles_state(k, feats)

    def render_geometry(self, kernel):
        from .render import geometry
        return geometry(kernel)

    def render_track(self, kernel, env):
        return kernel.road.xy
