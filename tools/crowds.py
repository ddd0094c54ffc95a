"""What the network says in crowds larger than SocNav1's, with and without the nearest-entity rule.

    .venv/bin/python tools/crowds.py [--model PATH] [--json]

Prints two tables (docs/crowds.md):

1. *Beside a person in a crowd*: random crowds of n people at one person per
   square metre (`bench.crowd_scene`, a square room of side sqrt(n) m), scored
   at 20 poses 0.25 m beside a person near the middle; the mean and the
   highest compliance, with every person in the graph and with each pose's
   nearest 20 (`sngnn_ros.core.nearest`).
2. *Far people dilute a near one*: one person 0.5 m in front of the robot,
   facing it, and n people standing 6 to 8 m away; the compliance at the
   robot, both ways.

3. *The scene cap* (the node's `max_people`, the people nearest the grid's
   centre, after `relevance_radius_m`, 6 m): a hall of 24 m x 24 m at 1, 0.5
   and 0.25 people per square metre, the robot-centred 8 m map at 0.1 m
   (exact, fixed heading), each cap against every person within 6 m of the
   grid: the worst cell, the share of cells more than 2 cost units off, and
   the mean difference.

SocNav1's mean label is 0.06 when the nearest person is within 0.5 m.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from sngnn_ros.core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.nearest import Nearest
from sngnn_ros.core.scene import Entity, Scene
from sngnn_ros.estimator.bounds import Bounds, Region, bound_snapshot
from sngnn_ros.estimator.pipeline import Snapshot
from sngnn_ros.offline.bench import crowd_scene

CROWDS = (10, 20, 40, 100, 200)
FAR = (0, 10, 20, 40, 80)
DENSITIES = (1.0, 0.5, 0.25)  # people per m2 in the hall of the scene-cap study
CAPS = (100, 200, 300)


def beside(est: ComplianceEstimator, n: int) -> tuple[float, float]:
    sc = crowd_scene(n, math.sqrt(n), seed=0)
    xy = np.array([(h.x, h.y) for h in sc.humans])
    middle = xy[np.argsort(np.hypot(xy[:, 0], xy[:, 1]))[:20]]
    poses = np.column_stack([middle[:, 0] + 0.25, middle[:, 1], np.zeros(len(middle))])
    s = est.score(sc, poses)
    return float(s.mean()), float(s.max())


def diluted(est: ComplianceEstimator, n: int) -> float:
    rng = np.random.default_rng(n)
    r, a = rng.uniform(6.0, 8.0, n), rng.uniform(-math.pi, math.pi, n)
    far = tuple(Entity(10 + i, float(r[i] * math.cos(a[i])), float(r[i] * math.sin(a[i])),
                       float(rng.uniform(-math.pi, math.pi))) for i in range(n))
    sc = Scene((Entity(1, 0.5, 0.0, math.pi),) + far, (), (),
               [(-9, -9), (9, -9), (9, 9), (-9, 9)])
    return float(est.score(sc, np.zeros((1, 3)))[0])


def capped(est: ComplianceEstimator, density: float) -> tuple[int, list[dict]]:
    """People within 6 m of the 8 m grid, and per cap: worst cell, % over 2, mean."""
    side = 24.0
    sc = crowd_scene(int(density * side * side), side, seed=0)
    snap = Snapshot(1, "map", sc.humans, (), sc.room, (0.0, 0.0, 0.0), None, 0, 0)
    region = Region(-4.0, -4.0, 4.0, 4.0)
    grid, pol = GridGeometry.centred(0.0, 0.0, 8, 8, 0.1), HeadingPolicy.fixed(0.0)

    def bounded(cap: int) -> tuple[int, np.ndarray]:  # the node's bounds, relevance 6 m
        people = bound_snapshot(snap, region, Bounds(6.0, cap, 0, 0))[0].people
        return len(people), compute_costmap(est, Scene(people, (), (), sc.room), grid, pol,
                                            evaluation="exact").cost.astype(int)

    n_near, full = bounded(0)
    rows = []
    for cap in CAPS:
        d = np.abs(bounded(cap)[1] - full)
        rows.append({"cap": cap, "max": int(d.max()),
                     "over_2_percent": 100.0 * float((d > 2).mean()), "mean": float(d.mean())})
    return n_near, rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    p.add_argument("--json", action="store_true", help="print a JSON object on the last line")
    args = p.parse_args()
    ests = {"all": ComplianceEstimator.load(args.model, nearest=Nearest(0, 0)),
            "nearest 20": ComplianceEstimator.load(args.model)}
    out: dict[str, list] = {"beside": [], "diluted": []}
    print("beside a person (0.25 m) in a crowd of n at 1 person/m2: compliance mean / max")
    print(f"{'n':>5}{'all in the graph':>22}{'nearest 20':>18}")
    for n in CROWDS:
        row = {k: beside(e, n) for k, e in ests.items()}
        out["beside"].append({"n": n} | {k: list(v) for k, v in row.items()})
        print(f"{n:>5}" + "".join(f"{f'{m:.2f} / {x:.2f}':>20}" for m, x in row.values()))
    print("\none person 0.5 m ahead, facing the robot, and n people 6-8 m away: compliance")
    print(f"{'n':>5}{'all in the graph':>22}{'nearest 20':>18}")
    for n in FAR:
        row = {k: diluted(e, n) for k, e in ests.items()}
        out["diluted"].append({"n": n} | row)
        print(f"{n:>5}" + "".join(f"{v:>20.2f}" for v in row.values()))
    print("\nthe scene cap, 8 m map at 0.1 m in a 24 m hall: worst cell / % over 2 / mean")
    print(f"{'people/m2':>10}{'within 6 m':>12}" + "".join(f"{f'cap {c}':>22}" for c in CAPS))
    out["capped"] = []
    for density in DENSITIES:
        n, rows = capped(ests["nearest 20"], density)
        out["capped"].append({"density": density, "within_6_m": n, "caps": rows})
        cells = [f"{r['max']} / {r['over_2_percent']:.1f} % / {r['mean']:.2f}" for r in rows]
        print(f"{density:>10g}{n:>12}" + "".join(f"{c:>22}" for c in cells))
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
