"""The figure eight on SUMO: Flow's network and routes as plain XML for netconvert, and the
setup of one SUMO simulation (svmix.sumo.sim.SumoSim) of it."""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from .start import flow_even_start
from .road import FigureEightRoad
from ...sumo import network
from ...sumo.network import vtypes, write_types, write_xml
from .params import FigureEight

#: Flow's figure-eight edge names, in route order.
FIGURE_EIGHT_EDGES = ("bottom", "top", "upper_ring", "right", "left", "lower_ring")


def _ring(cx: float, cy: float, r: float, th0: float, th1: float, n: int = 72) -> str:
    pts = []
    for k in range(n + 1):
        th = th0 + (th1 - th0) * k / n
        pts.append(f"{cx + r * math.cos(th):.4f},{cy + r * math.sin(th):.4f}")
    return " ".join(pts)


def _figure_eight_plain(sc: FigureEight, d: Path) -> None:
    """Flow's figure-eight network (flow/networks/figure_eight.py, as facts): the centre node
    has a radius of (2.9 + 3.3 lanes) / 2 = 3.1 m, which makes its internal lanes 9.4 m;
    every edge has an explicit length (r for the straights, 3 pi r / 2 for the rings, drawn
    with 40 points); edge priorities 78 (bottom, top) against 46 (right, left), so
    bottom->top is the major road of the priority junction (Flow's speed mode 1 disregards
    it: a driver brakes only for foes already in the junction)."""
    r = sc.radius_m
    radius = f' radius="{0.5 * (sc.junction_length_m - sc.lane_width_m):.4f}"'
    nodes = [("center", 0, 0, "priority", radius), ("bottom", 0, -r, "priority", ""),
             ("top", 0, r, "priority", ""), ("right", r, 0, "priority", ""),
             ("left", -r, 0, "priority", "")]
    write_xml(d / "net.nod.xml", "nodes",
           [f'<node id="{n}" x="{x}" y="{y}" type="{t}"{extra}/>'
            for n, x, y, t, extra in nodes])
    up = _ring(r, r, r, math.pi, -0.5 * math.pi, 39)  # (0, r) clockwise round (r, r) to (r, 0)
    lo = _ring(-r, -r, r, 0.5 * math.pi, 2.0 * math.pi, 39)  # (-r, 0) ccw to (0, -r)
    edges = [("bottom", "bottom", "center", 78, None), ("top", "center", "top", 78, None),
             ("upper_ring", "top", "right", None, up), ("right", "right", "center", 46, None),
             ("left", "center", "left", 46, None), ("lower_ring", "left", "bottom", None, lo)]
    lengths = {"bottom": r, "top": r, "right": r, "left": r,
               "upper_ring": sc.ring_length_m, "lower_ring": sc.ring_length_m}
    write_xml(d / "net.edg.xml", "edges", [
        f'<edge id="{e}" from="{a}" to="{b}" type="road"'
        + (f' priority="{pr}"' if pr is not None else "")
        + f' length="{lengths[e]:.4f}"'
        + (f' shape="{shape}"' if shape else "") + "/>" for e, a, b, pr, shape in edges])
    cons = [("bottom", "top"), ("top", "upper_ring"), ("upper_ring", "right"),
            ("right", "left"), ("left", "lower_ring"), ("lower_ring", "bottom")]
    write_xml(d / "net.con.xml", "connections", [
        f'<connection from="{a}" to="{b}" fromLane="0" toLane="0"/>' for a, b in cons])
    write_types(sc, d)


def figure_eight_routes(sc: FigureEight, path: Path, starts: list[tuple[str, float]],
                        rl: list[bool]) -> Path:
    """One vehicle per slot, evenly spaced at speed 0, each on a route that repeats the loop
    more often than any episode can use (vehicles never arrive)."""
    lines = vtypes(sc)
    loops = int(math.ceil(sc.horizon_steps * sc.dt_s * sc.speed_limit_mps
                          / sc.loop_length_m)) * 2 + 4
    order = list(FIGURE_EIGHT_EDGES)
    for i, (edge, pos) in enumerate(starts):
        k = order.index(edge)
        route = (order[k:] + order[:k]) * loops
        lines.append(f'<vehicle id="veh{i:02d}" type="{"rl" if rl[i] else "human"}" depart="0" '
                     f'departLane="0" departPos="{pos:.4f}" departSpeed="0">')
        lines.append(f'    <route edges="{" ".join(route)}"/>')
        lines.append('</vehicle>')
    write_xml(path, "routes", lines)
    return path


def write_network(sc, d: Path) -> None:
    _figure_eight_plain(sc, d)


def setup(sim) -> None:
    """The road, network, start positions, routes and fixed vehicle order of one SumoSim."""
    sc = sim.sc
    sim.road = FigureEightRoad(sc)
    d = network.network_dir(sc)
    sim.net = str(d / "net.net.xml")
    chain = network.lane_chain(d / "net.net.xml", FIGURE_EIGHT_EDGES + ("bottom",))
    chain = chain[:-1]
    sim.sumo_length = sum(length for _, length in chain)
    sim.scale = sim.road.length / sim.sumo_length  # SUMO loop -> native loop coordinate
    sim.offset = {}
    acc = 0.0
    for lane, length in chain:
        sim.offset[lane] = acc
        acc += length
    # start="flow": Flow's "uniform" start, computed as Flow computes it (its own edge
    # bookkeeping); start="clear": the native kernel's (evenly spaced, clear of the
    # crossing; a start inside a junction moves to the next edge's start).
    if sc.start == "flow":
        starts = flow_even_start(sc)
    else:
        starts = []
        for s in sim.road.start_positions(sc):
            s_sumo = s / sim.scale
            lane = max((ln for ln, _ in chain if sim.offset[ln] <= s_sumo + 1e-9),
                       key=lambda ln: sim.offset[ln])
            if lane.startswith(":"):
                k = [ln for ln, _ in chain].index(lane)
                lane = next(ln for ln, _ in chain[k:] if not ln.startswith(":"))
                pos = 0.0
            else:
                pos = s_sumo - sim.offset[lane]
            starts.append((lane[:-2], max(pos, sc.vehicle_length_m)))
    rl = np.zeros(sim.M, bool)
    rl[sc.rl_indices()] = True
    sim.rl_mask = rl
    sim.rl_cols = np.flatnonzero(rl)
    key = "-".join(f"{int(b)}" for b in rl)
    tag = hashlib.sha256((key + repr(starts) + str(sc.horizon_steps * sc.dt_s)).encode()
                         ).hexdigest()[:10]
    routes = d / f"routes-{tag}.rou.xml"
    if not routes.exists():
        tmp = d / f"routes-{tag}.{os.getpid()}.tmp"
        figure_eight_routes(sc, tmp, starts, list(rl))
        tmp.replace(routes)
    sim.routes = str(routes)
    sim.ids = [f"veh{i:02d}" for i in range(sim.M)]
    order = np.arange(sim.M)
    sim.leader = (order + 1) % sim.M if sim.M > 1 else np.full(sim.M, -1)
    sim.follower = (order - 1) % sim.M if sim.M > 1 else np.full(sim.M, -1)
