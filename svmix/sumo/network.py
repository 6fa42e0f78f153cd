"""SUMO network and demand files generated from the scenario dataclasses.

Files are written once per set of network-relevant parameters into a user cache directory
(`$SVMIX_CACHE` or `$XDG_CACHE_HOME/svmix/sumo`, keyed by a hash of those parameters and the
SUMO version), so netconvert runs once per machine, not once per environment.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

from ..scenarios.base import Scenario, spec_of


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
    keep.update(spec_of(sc).sumo_network_params(sc))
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
    spec_of(sc).write_sumo_network(sc, tmp)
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


def write_xml(path: Path, root: str, lines: list[str]) -> None:
    path.write_text(f"<{root}>\n" + "\n".join("    " + s for s in lines) + f"\n</{root}>\n")


def write_types(sc: Scenario, d: Path) -> None:
    write_xml(d / "net.typ.xml", "types", [
        f'<type id="road" numLanes="1" speed="{sc.speed_limit_mps}" '
        f'width="{sc.lane_width_m}" priority="1"/>'])


def vtypes(sc: Scenario) -> list[str]:
    """Human and RL vehicle types: SUMO's IDM with Flow's SumoCarFollowingParams defaults
    (speedDev 0.1, impatience 0.5, sigma 0.5), with the figure eight's vType (accel 2.6,
    decel 1.5: what drives on its internal lanes) or the merge's SUMO IDM and speed_dev.
    The RL type only differs in its colour (its speed mode ignores the bounds anyway)."""
    p, dev = spec_of(sc).sumo_vtype(sc)
    common = (f'length="{sc.vehicle_length_m}" minGap="{p.min_gap_m}" '
              f'maxSpeed="{sc.speed_limit_mps}" speedFactor="1" speedDev="{dev}" '
              f'carFollowModel="IDM" tau="{p.time_headway_s}" delta="{p.delta}" '
              f'emergencyDecel="{sc.emergency_decel_mps2}" collisionMinGapFactor="0" '
              'impatience="0.5" sigma="0.5"')
    return [f'<vType id="human" accel="{p.accel_mps2}" decel="{p.decel_mps2}" {common} '
            f'color="white"/>',
            f'<vType id="rl" accel="{p.accel_mps2}" decel="{p.decel_mps2}" {common} '
            f'color="red"/>']
