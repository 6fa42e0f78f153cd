"""Trace the figure eight's crossing on the SUMO backend, step by step, for one parity episode.

    python docs/parity/trace_crossing.py --seed 7 --set start=flow --steps 95

Prints, for every step in which a vehicle is on one of the centre junction's internal lanes,
each such vehicle's lane, position on it and speed, and at a collision SUMO's record of it.
It shows how SUMO orders a same-step pair at the crossing (needs svmix[sumo]).
"""
import argparse

import svmix
from svmix.commands.argtypes import field_overrides


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="FIELD=VALUE")
    a = ap.parse_args()
    sc = svmix.get_scenario("figureeight1", **field_overrides(a.overrides))
    from svmix.sumo.client import client
    env = svmix.make_vec_env(sc, backend="sumo", seed=a.seed, auto_reset=False)
    env.reset(a.seed)
    ls = client()
    try:
        for t in range(a.steps):
            _, _, _, term, _, _ = env.step(None)
            rows = [f"{vid} {ls.vehicle.getLaneID(vid)} {ls.vehicle.getLanePosition(vid):.2f} m "
                    f"{ls.vehicle.getSpeed(vid):.2f} m/s" for vid in ls.vehicle.getIDList()
                    if ls.vehicle.getLaneID(vid).startswith(":center")]
            if rows or term[0]:
                print(f"step {t + 1:4d}  " + " | ".join(rows))
            if term[0]:
                for c in ls.simulation.getCollisions():
                    print(f"  collision: {c.collider} into {c.victim} ({c.type}) on {c.lane} "
                          f"at {c.pos:.2f} m, {c.colliderSpeed:.2f} / {c.victimSpeed:.2f} m/s")
                break
    finally:
        env.close()


if __name__ == "__main__":
    main()
