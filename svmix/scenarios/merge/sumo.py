"""The merge on SUMO: Flow's network and flows as plain XML for netconvert, the junction's
lengths read back from the built network, and the setup of one SUMO simulation
(svmix.sumo.sim.SumoSim) of it."""

from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .start import flow_merge_start
from .road import MergeRoad
from ...sumo import network
from ...sumo.network import vtypes, write_xml
from .params import Merge

#: Merge routes (Flow's edge names).
MERGE_MAIN_EDGES = ("inflow_highway", "left", "center")
MERGE_RAMP_EDGES = ("inflow_merge", "bottom", "center")


def merge_point(net_file: Path) -> float:
    """Where the ramp joins the main road, along the main road's lane chain: the start of its
    last edge, past the junction's internal lane (which netconvert adds to the edges' own
    lengths: 24.5 m on merge1)."""
    main = network.lane_chain(net_file, MERGE_MAIN_EDGES)
    return float(sum(length for _, length in main[:-1]))


def ramp_length(net_file: Path) -> float:
    """The ramp's lane chain up to the main road's last edge (its edges, and the junction's
    internal lanes: 22.95 m of curve on merge1)."""
    ramp = network.lane_chain(net_file, MERGE_RAMP_EDGES)
    return float(sum(length for _, length in ramp[:-1]))


def _merge_plain(sc: Merge, d: Path) -> None:
    """Flow's merge network (flow/networks/merge.py, as facts): the centre node has a 10 m
    radius (its internal lanes are ~22.6 m), every edge an explicit length, and no edge
    priorities, so that netconvert picks the major road (the ramp, as in Flow's merge network)."""
    mx = sc.merge_x_m
    c, s = math.cos(math.radians(sc.merge_angle_deg)), math.sin(math.radians(sc.merge_angle_deg))
    ramp_len = sc.ramp_length_m
    nodes = [("inflow_highway", 0.0, 0.0, ""), ("left", sc.main_inflow_edge_m, 0.0, ""),
             ("center", mx, 0.0, ' radius="10"'), ("right", sc.main_length_m, 0.0, ""),
             ("inflow_merge", mx - ramp_len * c, -ramp_len * s, ""),
             ("bottom", mx - sc.ramp_m * c, -sc.ramp_m * s, "")]
    write_xml(d / "net.nod.xml", "nodes",
           [f'<node id="{n}" x="{x:.4f}" y="{y:.4f}"{extra}/>' for n, x, y, extra in nodes])
    edges = [("inflow_highway", "inflow_highway", "left", sc.main_inflow_edge_m),
             ("left", "left", "center", sc.pre_merge_m),
             ("center", "center", "right", sc.post_merge_m),
             ("inflow_merge", "inflow_merge", "bottom", sc.ramp_inflow_edge_m),
             ("bottom", "bottom", "center", sc.ramp_m)]
    write_xml(d / "net.edg.xml", "edges", [
        f'<edge id="{e}" from="{a}" to="{b}" type="road" length="{length:.4f}"/>'
        for e, a, b, length in edges])
    write_xml(d / "net.typ.xml", "types", [
        f'<type id="road" numLanes="1" speed="{sc.speed_limit_mps}" '
        f'width="{sc.lane_width_m}"/>'])


def _merge_routes(sc: Merge, d: Path) -> None:
    """Flows as Flow writes them: each stream equally spaced in time (vehsPerHour), a
    blocked entry delays the departure (a vehicle waits until the entry is clear); and
    the scenario's initial humans at rest where Flow's "uniform" start puts them."""
    end = sc.horizon_steps * sc.dt_s + 3600.0
    lines = vtypes(sc)
    lines.append(f'<route id="main" edges="{" ".join(MERGE_MAIN_EDGES)}"/>')
    lines.append(f'<route id="ramp" edges="{" ".join(MERGE_RAMP_EDGES)}"/>')
    for i, (edge, pos) in enumerate(flow_merge_start(sc)):
        chain = MERGE_MAIN_EDGES if edge in MERGE_MAIN_EDGES else MERGE_RAMP_EDGES
        lines.append(f'<vehicle id="init_{i}" type="human" depart="0" departLane="0" '
                     f'departPos="{pos:.3f}" departSpeed="0">')
        lines.append(f'    <route edges="{" ".join(chain[chain.index(edge):])}"/>')
        lines.append('</vehicle>')
    for k, (road, vph, is_rl, speed) in enumerate(sc.inflow_streams()):
        fid = f"{road}_{'rl' if is_rl else 'human'}"
        lines.append(f'<flow id={quoteattr(fid)} type="{"rl" if is_rl else "human"}" '
                     f'route="{road}" begin="0" end="{end}" vehsPerHour="{vph}" '
                     f'departLane="0" departPos="base" departSpeed="{speed}"/>')
    write_xml(d / "routes.rou.xml", "routes", lines)


def write_network(sc, d: Path) -> None:
    _merge_plain(sc, d)
    _merge_routes(sc, d)


def setup(sim) -> None:
    """The network, lane offsets along the main-road axis and the road of one SumoSim."""
    sc = sim.sc
    d = network.network_dir(sc)
    sim.net = str(d / "net.net.xml")
    sim.routes = str(d / "routes.rou.xml")
    main = network.lane_chain(d / "net.net.xml", MERGE_MAIN_EDGES)
    ramp = network.lane_chain(d / "net.net.xml", MERGE_RAMP_EDGES)
    sim.offset, sim.ramp_lanes = {}, set()
    acc = 0.0
    for lane, length in main:
        sim.offset[lane] = acc
        acc += length
    sim.main_length = acc
    # The ramp's end (where it meets the main road's last edge) sits at the merge point
    # of the main-road axis, as in the native kernel.
    end = sim.offset[main[-1][0]]
    back = end
    for lane, length in reversed(ramp[:-1]):
        back -= length
        sim.offset[lane] = back
        sim.ramp_lanes.add(lane)
    sim.merge_x = end
    # positions (and the xy the observations see) on SUMO's own lengths: the main road
    # passes the junction's internal lane before the ramp joins it
    sim.road = MergeRoad(sc, junction_m=end - sc.merge_x_m,
                         ramp_junction_m=end - back - sc.ramp_length_m)
    sim.zone_start = end - sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
