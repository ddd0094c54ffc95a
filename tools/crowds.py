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

SocNav1's mean label is 0.06 when the nearest person is within 0.5 m.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.nearest import Nearest
from sngnn_ros.core.scene import Entity, Scene
from sngnn_ros.offline.bench import crowd_scene

CROWDS = (10, 20, 40, 100, 200)
FAR = (0, 10, 20, 40, 80)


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
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
