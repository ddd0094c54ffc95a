"""How motion could enter the network's scene: the alternatives measured for issue 24.

On the cases of `sngnn walkers` (sngnn_ros.offline.walkers: every 10th annotated frame,
walkers faster than 0.5 m/s, ahead = 1.2 s later, behind = reflected, 8 headings), each
alternative's share of cases where ahead costs more, mean gap, ahead / behind means, the
compliance at the walker's present position ("now": a person is there), and what it costs
per map: person nodes added per walker and network passes (scenes scored) per map:

- off: velocities unused (today);
- nodes k: the shipped design, k predicted person nodes per walker over the horizon,
  not counted by the room node (`core.motion.with_predictions`);
- nodes k, room counts them: the same nodes also counted by the room node's features;
- moved to t: each walker's own node moved to p + v t (no extra node);
- K scenes, min: the scene scored with the walkers at p + v t for K times t over
  [0, horizon], the least compliance per pose (K passes per map).

    .venv/bin/python tools/walkers_alternatives.py --data ../shared/pedestrians
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable

import numpy as np

from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.motion import Motion, movers, with_predictions
from sngnn_ros.core.scene import Entity, Scene
from sngnn_ros.offline.walkers import (
    OBSMAT,
    WalkerCase,
    folders,
    read_obsmat,
    summarise,
    walker_cases,
)

Scorer = Callable[[Scene, np.ndarray], np.ndarray]


def moved(scene: Scene, t: float, motion: Motion) -> Scene:
    """The scene with every walker (as `movers` sees them) at p + v t."""
    walking = set(movers(scene, motion))
    humans = tuple(Entity(e.id, e.x + e.vx * t, e.y + e.vy * t, e.yaw) if k in walking else e
                   for k, e in enumerate(scene.humans))
    return Scene(humans, scene.objects, scene.interactions, scene.room)


def alternatives(est: ComplianceEstimator, horizon: float
                 ) -> dict[str, tuple[Scorer, int, int]]:
    """name -> (scorer, person nodes added per walker, scenes scored per map)."""
    m = Motion(horizon_s=horizon)
    out: dict[str, tuple[Scorer, int, int]] = {"off": (lambda sc, p: est.score(sc, p), 0, 1)}
    for k in (1, 2, 3):
        mk = Motion(horizon_s=horizon, steps=k)
        out[f"nodes {k}"] = (lambda sc, p, mk=mk: est.score(with_predictions(sc, mk), p), k, 1)
        out[f"nodes {k}, room counts them"] = (lambda sc, p, mk=mk: est.score(
            dataclasses.replace(with_predictions(sc, mk), predicted=0), p), k, 1)
    for frac in (0.5, 2 / 3):
        t = frac * horizon
        out[f"moved to {t:g} s"] = (lambda sc, p, t=t: est.score(moved(sc, t, m), p), 0, 1)
    for n in (2, 3):
        times = np.linspace(0.0, horizon, n)
        out[f"{n} scenes, min"] = (lambda sc, p, times=times: np.min(
            [est.score(moved(sc, float(t), m), p) for t in times], axis=0), 0, n)
    return out


def measure(score: Scorer, cases: list[WalkerCase], headings: int = 8
            ) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) ahead / behind means and (n,) now means."""
    yaws = 2 * math.pi * np.arange(headings) / headings
    pairs, now = [], []
    for c in cases:
        centre = (0.5 * (c.ahead[0] + c.behind[0]), 0.5 * (c.ahead[1] + c.behind[1]))
        pts = np.repeat(np.array([c.ahead, c.behind, centre]), headings, axis=0)
        poses = np.column_stack([pts, np.tile(yaws, 3)])
        comp = np.asarray(score(c.scene, poses), dtype=np.float64).reshape(3, headings)
        pairs.append(comp[:2].mean(axis=1))
        now.append(comp[2].mean())
    return np.array(pairs), np.array(now)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="obsmat.txt folder or a folder of them")
    ap.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    ap.add_argument("--horizon", type=float, default=1.2, help="[s] (default 1.2)")
    args = ap.parse_args(argv)
    est = ComplianceEstimator.load(args.model, workers=1)
    cases = [c for p in folders(args.data) for c in walker_cases(read_obsmat(p / OBSMAT))]
    print(f"{len(cases)} cases, horizon {args.horizon:g} s")
    print("| alternative | ahead costlier | gap | ahead | behind | now | time per case |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    base = None
    for name, score in alternatives(est, args.horizon).items():
        pairs, now, spent = measure(score, cases)
        s = summarise(pairs)
        base = base or spent
        print(f"| {name} | {100 * s['ahead_costlier']:.1f} % | {s['gap']:.3f} | "
              f"{s['ahead']:.3f} | {s['behind']:.3f} | {now.mean():.3f} | "
              f"{spent / base:.2f}x |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
