"""SUMO network and demand files generated from the scenario dataclasses.

Files are written once per set of network-relevant parameters into a user cache directory
(`$SVMIX_CACHE` or `$XDG_CACHE_HOME/svmix/sumo`, keyed by a hash of those parameters and the
SUMO version), so netconvert runs once per machine, not once per environment.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..scenarios import FigureEight, Merge, Scenario
from ..sim.flow_start import flow_even_start  # noqa: F401  (the SUMO mode's start)
from ..sim.flow_start import flow_merge_start

#: Flow's figure-eight edge names, in route order.
FIGURE_EIGHT_EDGES = ("bottom", "top", "upper_ring", "right", "left", "lower_ring")
#: Merge routes (Flow's edge names).
MERGE_MAIN_EDGES = ("inflow_highway", "left", "center")
MERGE_RAMP_EDGES = ("inflow_merge", "bottom", "center")


def sumo_home() -> str:
    import sumo  # the eclipse-sumo wheel
    return sumo.SUMO_HOME


def sumo_binary(name: str) -> str:
    return os.path.join(sumo_home(), "bin", name)


def cache_root() -> Path:
    root = os.environ.get("SVMIX_CACHE")
    if root:
        return Path(root) / "sumo"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "svmix" / "sumo"


def _network_params(sc: Scenario) -> dict:
    """The scenario fields that shape the network and demand files."""
    keep = {"kind": type(sc).__name__, "lane_width_m": sc.lane_width_m,
            "speed_limit_mps": sc.speed_limit_mps, "vehicle_length_m": sc.vehicle_length_m,
            "human": sc.to_dict()["human"], "emergency_decel_mps2": sc.emergency_decel_mps2,
            "rl_accel": (sc.rl_accel_min_mps2, sc.rl_accel_max_mps2),
            "horizon_s": sc.horizon_steps * sc.dt_s, "format": 5}
    if isinstance(sc, FigureEight):
        keep.update(radius_m=sc.radius_m, num_vehicles=sc.num_vehicles,
                    junction_length_m=sc.junction_length_m,
                    junction_human=sc.to_dict()["junction_human"])
    else:
        d = sc.to_dict()
        for k in ("main_inflow_edge_m", "pre_merge_m", "post_merge_m", "ramp_inflow_edge_m",
                  "ramp_m", "merge_angle_deg", "main_inflow_vph", "rl_fraction",
                  "ramp_inflow_vph", "main_depart_speed_mps", "ramp_depart_speed_mps",
                  "speed_dev", "initial_humans"):
            keep[k] = d[k]
    return keep


def network_dir(sc: Scenario, start_positions=None) -> Path:
    """Directory holding net.net.xml and routes.rou.xml for the scenario (built if missing)."""
    params = _network_params(sc)
    if start_positions is not None:
        params["start"] = [round(float(s), 6) for s in start_positions]
    try:
        from importlib.metadata import version
        params["sumo_version"] = version("eclipse-sumo")
    except Exception:  # pragma: no cover
        params["sumo_version"] = "unknown"
    key = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    out = cache_root() / f"{params['kind'].lower()}-{key}"
    if (out / "net.net.xml").exists():
        return out
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    tmp.mkdir(parents=True, exist_ok=True)
    if isinstance(sc, FigureEight):
        _figure_eight_plain(sc, tmp)
    elif isinstance(sc, Merge):
        _merge_plain(sc, tmp)
        _merge_routes(sc, tmp)
    else:  # pragma: no cover
        raise ValueError(f"no SUMO network for scenario type {type(sc).__name__}")
    _netconvert(tmp)
    (tmp / "params.json").write_text(json.dumps(params, indent=1, sort_keys=True))
    try:
        os.replace(tmp, out)
    except OSError:  # another process built it first
        pass
    return out if (out / "net.net.xml").exists() else tmp


def lane_chain(net_file: Path, edges: list[str] | tuple[str, ...]) -> list[tuple[str, float]]:
    """(lane id, length) of every lane a vehicle drives through along `edges` (lane 0 of each
    edge and the junction-internal lanes between them), in order, read from the net file."""
    import xml.etree.ElementTree as ET
    root = ET.parse(net_file).getroot()
    length = {ln.get("id"): float(ln.get("length")) for ln in root.iter("lane")}
    conns = {}
    for c in root.iter("connection"):
        conns[(c.get("from"), c.get("fromLane"), c.get("to"))] = c.get("via")
    out = []
    for k, e in enumerate(edges):
        lane = f"{e}_0"
        out.append((lane, length[lane]))
        if k + 1 == len(edges):
            break
        nxt = edges[k + 1]
        via = conns.get((e, "0", nxt))
        while via:
            out.append((via, length[via]))
            via = conns.get((via.rsplit("_", 1)[0], via.rsplit("_", 1)[1], nxt))
    return out


def merge_point(net_file: Path) -> float:
    """Where the ramp joins the main road, along the main road's lane chain: the start of its
    last edge, past the junction's internal lane (which netconvert adds to the edges' own
    lengths: 24.5 m on merge1)."""
    main = lane_chain(net_file, MERGE_MAIN_EDGES)
    return float(sum(length for _, length in main[:-1]))


def ramp_length(net_file: Path) -> float:
    """The ramp's lane chain up to the main road's last edge (its edges, and the junction's
    internal lanes: 22.95 m of curve on merge1)."""
    ramp = lane_chain(net_file, MERGE_RAMP_EDGES)
    return float(sum(length for _, length in ramp[:-1]))


def _netconvert(d: Path) -> None:
    """netconvert as Flow calls it: its node, edge, type (and connection) files, internal
    links on and turnarounds off, nothing else."""
    cmd = [sumo_binary("netconvert"),
           "--node-files", str(d / "net.nod.xml"), "--edge-files", str(d / "net.edg.xml"),
           "--type-files", str(d / "net.typ.xml"),
           "--output-file", str(d / "net.net.xml"),
           "--no-internal-links", "false", "--no-turnarounds", "true",
           "--no-warnings", "true"]
    if (d / "net.con.xml").exists():
        cmd += ["--connection-files", str(d / "net.con.xml")]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"netconvert failed ({res.returncode}): {res.stderr.strip()}")


def _write(path: Path, root: str, lines: list[str]) -> None:
    path.write_text(f"<{root}>\n" + "\n".join("    " + s for s in lines) + f"\n</{root}>\n")


def _types(sc: Scenario, d: Path) -> None:
    _write(d / "net.typ.xml", "types", [
        f'<type id="road" numLanes="1" speed="{sc.speed_limit_mps}" '
        f'width="{sc.lane_width_m}" priority="1"/>'])


def _vtypes(sc: Scenario) -> list[str]:
    """Human and RL vehicle types: SUMO's IDM with Flow's SumoCarFollowingParams defaults
    (speedDev 0.1, impatience 0.5, sigma 0.5), with the figure eight's vType (accel 2.6,
    decel 1.5: what drives on its internal lanes) or the merge's SUMO IDM and speed_dev.
    The RL type only differs in its colour (its speed mode ignores the bounds anyway)."""
    p = sc.junction_human if isinstance(sc, FigureEight) else sc.human
    dev = sc.speed_dev if isinstance(sc, Merge) else 0.1
    common = (f'length="{sc.vehicle_length_m}" minGap="{p.min_gap_m}" '
              f'maxSpeed="{sc.speed_limit_mps}" speedFactor="1" speedDev="{dev}" '
              f'carFollowModel="IDM" tau="{p.time_headway_s}" delta="{p.delta}" '
              f'emergencyDecel="{sc.emergency_decel_mps2}" collisionMinGapFactor="0" '
              'impatience="0.5" sigma="0.5"')
    return [f'<vType id="human" accel="{p.accel_mps2}" decel="{p.decel_mps2}" {common} '
            f'color="white"/>',
            f'<vType id="rl" accel="{p.accel_mps2}" decel="{p.decel_mps2}" {common} '
            f'color="red"/>']


# -- figure eight ----------------------------------------------------------------------------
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
    _write(d / "net.nod.xml", "nodes",
           [f'<node id="{n}" x="{x}" y="{y}" type="{t}"{extra}/>'
            for n, x, y, t, extra in nodes])
    up = _ring(r, r, r, math.pi, -0.5 * math.pi, 39)  # (0, r) clockwise round (r, r) to (r, 0)
    lo = _ring(-r, -r, r, 0.5 * math.pi, 2.0 * math.pi, 39)  # (-r, 0) ccw to (0, -r)
    edges = [("bottom", "bottom", "center", 78, None), ("top", "center", "top", 78, None),
             ("upper_ring", "top", "right", None, up), ("right", "right", "center", 46, None),
             ("left", "center", "left", 46, None), ("lower_ring", "left", "bottom", None, lo)]
    lengths = {"bottom": r, "top": r, "right": r, "left": r,
               "upper_ring": sc.ring_length_m, "lower_ring": sc.ring_length_m}
    _write(d / "net.edg.xml", "edges", [
        f'<edge id="{e}" from="{a}" to="{b}" type="road"'
        + (f' priority="{pr}"' if pr is not None else "")
        + f' length="{lengths[e]:.4f}"'
        + (f' shape="{shape}"' if shape else "") + "/>" for e, a, b, pr, shape in edges])
    cons = [("bottom", "top"), ("top", "upper_ring"), ("upper_ring", "right"),
            ("right", "left"), ("left", "lower_ring"), ("lower_ring", "bottom")]
    _write(d / "net.con.xml", "connections", [
        f'<connection from="{a}" to="{b}" fromLane="0" toLane="0"/>' for a, b in cons])
    _types(sc, d)


def figure_eight_routes(sc: FigureEight, path: Path, starts: list[tuple[str, float]],
                        rl: list[bool]) -> Path:
    """One vehicle per slot, evenly spaced at speed 0, each on a route that repeats the loop
    more often than any episode can use (vehicles never arrive)."""
    lines = _vtypes(sc)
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
    _write(path, "routes", lines)
    return path


# -- merge ----------------------------------------------------------------------------------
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
    _write(d / "net.nod.xml", "nodes",
           [f'<node id="{n}" x="{x:.4f}" y="{y:.4f}"{extra}/>' for n, x, y, extra in nodes])
    edges = [("inflow_highway", "inflow_highway", "left", sc.main_inflow_edge_m),
             ("left", "left", "center", sc.pre_merge_m),
             ("center", "center", "right", sc.post_merge_m),
             ("inflow_merge", "inflow_merge", "bottom", sc.ramp_inflow_edge_m),
             ("bottom", "bottom", "center", sc.ramp_m)]
    _write(d / "net.edg.xml", "edges", [
        f'<edge id="{e}" from="{a}" to="{b}" type="road" length="{length:.4f}"/>'
        for e, a, b, length in edges])
    _write(d / "net.typ.xml", "types", [
        f'<type id="road" numLanes="1" speed="{sc.speed_limit_mps}" '
        f'width="{sc.lane_width_m}"/>'])


def _merge_routes(sc: Merge, d: Path) -> None:
    """Flows as Flow writes them: each stream equally spaced in time (vehsPerHour), a
    blocked entry delays the departure (a vehicle waits until the entry is clear); and
    the scenario's initial humans at rest where Flow's "uniform" start puts them."""
    end = sc.horizon_steps * sc.dt_s + 3600.0
    lines = _vtypes(sc)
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
    _write(d / "routes.rou.xml", "routes", lines)
