"""Where the adaptive costmap misses: the worst cells of one scene's map, and what lies there.

    .venv/bin/python tools/adaptive_miss.py SCENE [--model PATH] [--data FILE]
        [--map 8:0.05:8] [--top 12] [--png OUT.png]

SCENE is a SocNav1 identifier ("01864 A"). For every cell whose adaptive
cost is more than 2 units off the exact one it prints the error, the block
size the cell was interpolated in, and the distances to the nearest human or
object, interaction segment (between the two parties) and wall; --png draws
the exact map, the adaptive one and their difference side by side.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from sngnn_ros.core.adaptive import adaptive_compliance
from sngnn_ros.core.costmap import (
    GridGeometry,
    HeadingPolicy,
    compliance_to_cost,
    compute_costmap,
)
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.resources import default_model_path
from sngnn_ros.core.scene import read_socnav1


def seg_dist(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-12), 0, 1)
    return np.hypot(px - ax - t * dx, py - ay - t * dy)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scene")
    p.add_argument("--model", default=None)
    p.add_argument("--data", default="../shared/socnav1/socnav_dev.json")
    p.add_argument("--map", default="8:0.05:8")
    p.add_argument("--top", type=int, default=12)
    p.add_argument("--png", default=None)
    a = p.parse_args(argv)
    size, res, heads = (float(v) for v in a.map.split(":"))
    est = ComplianceEstimator.load(a.model or default_model_path())
    ls = next((s for s in read_socnav1(a.data) if s.identifier == a.scene), None)
    if ls is None:
        print(f"no scene {a.scene!r} in {a.data}", file=sys.stderr)
        return 2
    sc = ls.scene
    grid = GridGeometry.centred(0.0, 0.0, size, size, res)
    pol = HeadingPolicy.fixed(0.0) if heads == 1 else HeadingPolicy.around(int(heads), "min")
    plan = est.plan(sc)
    ex = compute_costmap(est, sc, grid, pol, plan=plan)
    ad = adaptive_compliance(est, plan, sc, (grid.origin_x, grid.origin_y), res, ex.inside,
                             pol.yaws, pol.aggregate)  # what compute_costmap's adaptive runs
    ad_cost = compliance_to_cost(np.where(ex.inside, ad.compliance, 1.0))
    d = ad_cost.astype(int) - ex.cost.astype(int)
    d[~ex.inside] = 0
    print(f"{a.scene}: {int(ex.inside.sum())} cells, max |d| {np.abs(d).max()}, "
          f"> 2: {(np.abs(d) > 2).sum()}, poses {ad.n_poses} / {ex.n_poses}")
    rows, cols = np.nonzero(np.abs(d) > 2)
    order = np.argsort(-np.abs(d[rows, cols]))[: a.top]
    ents = {e.id: e for e in (*sc.humans, *sc.objects)}
    room = np.vstack([sc.room, sc.room[:1]])
    block = ad.block
    for i in order:
        r, c = rows[i], cols[i]
        x = grid.origin_x + (c + 0.5) * res
        y = grid.origin_y + (r + 0.5) * res
        de = min(math.hypot(x - e.x, y - e.y) for e in ents.values())
        dl = min((seg_dist(x, y, ents[it.a].x, ents[it.a].y, ents[it.b].x, ents[it.b].y)
                  for it in sc.interactions), default=math.inf)
        dw = min(seg_dist(x, y, *room[k], *room[k + 1]) for k in range(len(room) - 1))
        b = f" block {block[r, c]}" if block[r, c] else " scored"
        print(f"  cell ({r},{c}) x {x:+.3f} y {y:+.3f}: exact {ex.cost[r, c]:3d} adaptive "
              f"{ad_cost[r, c]:3d} ({d[r, c]:+d}){b}; entity {de:.2f} m, link {dl:.2f} m, "
              f"wall {dw:.2f} m")
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 3, figsize=(15, 5))
        ext = (grid.origin_x, grid.origin_x + grid.width * res,
               grid.origin_y, grid.origin_y + grid.height * res)
        for k, (img, title) in enumerate(((ex.cost, "exact"), (ad_cost, "adaptive"),
                                          (d, "adaptive - exact"))):
            m = np.where(ex.inside, img, np.nan)
            ax[k].imshow(m, origin="lower", extent=ext,
                         cmap="RdBu" if k == 2 else "viridis",
                         vmin=-6 if k == 2 else 0, vmax=6 if k == 2 else 100)
            ax[k].set_title(title)
            for e in sc.humans:
                ax[k].plot(e.x, e.y, "wo", ms=4)
            for it in sc.interactions:
                ax[k].plot([ents[it.a].x, ents[it.b].x], [ents[it.a].y, ents[it.b].y], "w-",
                           lw=0.5)
        fig.savefig(a.png, dpi=110, bbox_inches="tight")
        print(f"wrote {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
