"""Whether two `sngnn navigate --out` runs give the same figures: per layer and factor that
both ran, over the episodes both ran, how many records are identical, and for each metric
both means and the paired difference (B - A) with its bootstrap 95 % interval.

For a change that should not move the benchmark's figures but may change single episodes
(the planner's A* search picking another of equally cheap paths: docs/speed.md).

    python tools/same_figures.py A.json B.json [--metrics success spl within_1.2 ...]
        [--rename LAYER_IN_A LAYER_IN_B ...]

`--rename` pairs a layer of A with a layer of B of another name (the same map under an
option given in A and a default in B: 'gat{grid_mode=room}' and 'gat').
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict

from sngnn_ros.offline.navigate.episodes import record_key
from sngnn_ros.offline.navigate.metrics import bootstrap_mean
from sngnn_ros.offline.navigate.run import WALKER

DEFAULT = ("success", "spl", "time_to_goal", "min_dist", "within_0.5", "within_1.2",
           "crosses")


def _records(path: str, rename: dict[str, str] | None = None) -> dict[tuple, dict]:
    """The run's records by (layer, factor, episode); layers named in `rename` take the
    name it gives (and the record compared is renamed too)."""
    with open(path, encoding="utf-8") as f:
        run = json.load(f)
    out = {}
    for r in run["records"]:
        if r.get("layer") == WALKER:
            continue
        if rename and r["layer"] in rename:
            r = {**r, "layer": rename[r["layer"]]}
        out[(r["layer"], r["factor"], *record_key(r))] = r
    return out


def compare(a: dict[tuple, dict], b: dict[tuple, dict], metrics: tuple[str, ...]
            ) -> list[dict]:
    """One row per (layer, factor) of both: n (the episodes of both), identical records,
    and per metric (mean A, mean B, paired difference, low, high)."""
    common = [key for key in a if key in b]
    if not common:
        raise ValueError("the two runs share no layer, factor and episode")
    groups: dict[tuple, list[tuple]] = defaultdict(list)
    for key in common:
        groups[key[:2]].append(key)
    rows = []
    for (layer, factor), keys in groups.items():
        row: dict = {"layer": layer, "factor": factor, "n": len(keys),
                     "identical": sum(a[k] == b[k] for k in keys)}
        for m in metrics:
            pairs = [(a[k].get(m), b[k].get(m)) for k in keys]
            pairs = [(x, y) for x, y in pairs if x is not None and y is not None
                     and math.isfinite(x) and math.isfinite(y)]
            if not pairs:
                continue
            diff = bootstrap_mean([y - x for x, y in pairs])
            row[m] = (sum(x for x, _ in pairs) / len(pairs), sum(y for _, y in pairs)
                      / len(pairs), *diff)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--metrics", nargs="+", default=list(DEFAULT))
    p.add_argument("--rename", nargs=2, action="append", default=[],
                   metavar=("LAYER_IN_A", "LAYER_IN_B"),
                   help="pair A's layer of the first name with B's of the second")
    args = p.parse_args(argv)
    rows = compare(_records(args.a, dict(args.rename)), _records(args.b),
                   tuple(args.metrics))
    shown = [m for m in args.metrics if any(m in r for r in rows)]
    print("| layer | W | n | identical | " + " | ".join(f"{m}: A / B, B - A [95 %]"
                                                      for m in shown) + " |")
    print("| --- | --- | --- | --- | " + " | ".join("---" for _ in shown) + " |")
    outside = 0
    for r in rows:
        cells = []
        for m in shown:
            if m not in r:
                cells.append("—")
                continue
            ma, mb, d, lo, hi = r[m]
            outside += not (lo <= 0 <= hi)
            cells.append(f"{ma:.3f} / {mb:.3f}, {d:+.3f} [{lo:+.3f}, {hi:+.3f}]")
        w = "—" if r["factor"] is None else f"{r['factor']:g}"
        print(f"| {r['layer']} | {w} | {r['n']} | {r['identical']} | " + " | ".join(cells)
              + " |")
    print(f"{sum(r['identical'] for r in rows)} of {sum(r['n'] for r in rows)} records "
          f"identical; {outside} paired intervals exclude 0", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
