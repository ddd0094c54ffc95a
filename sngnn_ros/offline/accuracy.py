"""`sngnn accuracy`: the adaptive costmap's error against the exact one, over a SocNav1 file.

For every scene and every map kind (grid size [m], resolution [m/cell],
robot heading fixed at the scene's robot yaw or the worst of n headings) the
exact and the adaptive map are made with `compute_costmap` on a grid centred
on the robot (SocNav1 scenes are in the robot's frame: robot at the origin,
yaw 0), and the published integer costs 0..100 of the cells inside the room
are compared. Per map kind it reports max |Δcost|, the share of cells with
|Δcost| > 1 and > 2, mean |Δcost|, the poses the adaptive map scored against
the exact one, and the worst scenes by name.

The statistics are kept as sums and counts (`MapStats`), so the reports of
disjoint scene ranges (`--scenes 0:200` ...) merge exactly (`--merge`).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..core.costmap import AdaptiveSettings, GridGeometry, HeadingPolicy, compute_costmap
from ..core.engine import ComplianceEstimator
from ..core.scene import LabelledScene

WORST_KEPT = 5


@dataclass(frozen=True)
class MapKind:
    """One kind of map: size [m] (square), resolution [m/cell], headings (1 = fixed at yaw 0)."""

    size_m: float
    resolution: float
    headings: int

    @property
    def name(self) -> str:
        head = "fixed heading" if self.headings == 1 else f"worst of {self.headings} headings"
        return f"{self.size_m:g} m @ {self.resolution:g} m, {head}"

    def policy(self) -> HeadingPolicy:
        return HeadingPolicy.fixed(0.0) if self.headings == 1 else HeadingPolicy.around(
            self.headings, "min")

    def grid(self) -> GridGeometry:
        return GridGeometry.centred(0.0, 0.0, self.size_m, self.size_m, self.resolution)


DEFAULT_KINDS = (MapKind(8.0, 0.1, 1), MapKind(8.0, 0.05, 1), MapKind(8.0, 0.1, 8),
                 MapKind(8.0, 0.05, 8))


@dataclass
class MapStats:
    """Error counts of one map kind over the scenes seen so far (costs 0..100)."""

    kind: str
    scenes: int = 0
    cells: int = 0  # cells inside the room, summed over scenes
    abs_sum: int = 0  # Σ |Δcost|
    over1: int = 0  # cells with |Δcost| > 1
    over2: int = 0  # cells with |Δcost| > 2
    over5: int = 0  # cells with |Δcost| > 5
    max_abs: int = 0
    poses_adaptive: int = 0
    poses_exact: int = 0
    worst: list[tuple[int, float, str]] = field(default_factory=list)  # (max, mean, scene)

    def add(self, scene: str, exact: np.ndarray, approx: np.ndarray, poses_adaptive: int,
            poses_exact: int) -> None:
        """Add one scene's inside-room costs (exact and adaptive, same cells)."""
        d = np.abs(exact.astype(np.int64) - approx.astype(np.int64))
        self.scenes += 1
        self.cells += d.size
        self.abs_sum += int(d.sum())
        self.over1 += int((d > 1).sum())
        self.over2 += int((d > 2).sum())
        self.over5 += int((d > 5).sum())
        worst = int(d.max(initial=0))
        self.max_abs = max(self.max_abs, worst)
        self.poses_adaptive += poses_adaptive
        self.poses_exact += poses_exact
        self.worst.append((worst, float(d.mean()) if d.size else 0.0, scene))
        self.worst = sorted(self.worst, reverse=True)[:WORST_KEPT]

    def merge(self, other: MapStats) -> None:
        for name in ("scenes", "cells", "abs_sum", "over1", "over2", "over5",
                     "poses_adaptive", "poses_exact"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.max_abs = max(self.max_abs, other.max_abs)
        self.worst = sorted([tuple(w) for w in self.worst + other.worst],
                            reverse=True)[:WORST_KEPT]

    def summary(self) -> dict[str, Any]:
        n = max(self.cells, 1)
        return asdict(self) | {
            "mean_abs": self.abs_sum / n,
            "share_over1": self.over1 / n,
            "share_over2": self.over2 / n,
            "share_within2": 1.0 - self.over2 / n,
            "pose_ratio": self.poses_adaptive / max(self.poses_exact, 1),
        }


def measure(estimator: ComplianceEstimator, scenes: Sequence[LabelledScene],
            kinds: Sequence[MapKind] = DEFAULT_KINDS, settings: AdaptiveSettings | None = None,
            progress: Callable[[int], None] | None = None) -> dict[str, MapStats]:
    """Compare exact and adaptive maps of every scene, for every map kind."""
    stats = {k.name: MapStats(k.name) for k in kinds}
    for i, ls in enumerate(scenes):
        plan = estimator.plan(ls.scene)
        for k in kinds:
            grid, pol = k.grid(), k.policy()
            ex = compute_costmap(estimator, ls.scene, grid, pol, plan=plan)
            ad = compute_costmap(estimator, ls.scene, grid, pol, plan=plan, evaluation="adaptive",
                                 adaptive=settings)
            m = ex.inside
            stats[k.name].add(ls.identifier, ex.cost[m], ad.cost[m], int(ad.n_poses or 0),
                              int(ex.n_poses or 0))
        if progress is not None:
            progress(i)
    return stats


def report(stats: dict[str, MapStats], settings: AdaptiveSettings, log=sys.stdout) -> dict:
    """Print the table and return the JSON-able report."""
    print(f"adaptive settings: {settings}", file=log)
    print(f"{'map':<40}{'scenes':>7}{'cells':>11}{'max':>5}{'>1 %':>9}{'>2 %':>9}"
          f"{'mean':>8}{'poses':>8}", file=log)
    out = {}
    for name, st in stats.items():
        s = st.summary()
        out[name] = s
        print(f"{name:<40}{st.scenes:>7}{st.cells:>11}{st.max_abs:>5}"
              f"{100 * s['share_over1']:>9.4f}{100 * s['share_over2']:>9.4f}"
              f"{s['mean_abs']:>8.4f}{s['pose_ratio']:>8.3f}", file=log)
        names = ", ".join(f"{w[2]} ({w[0]}, mean {w[1]:.2f})" for w in st.worst)
        print(f"    worst scenes (max |dcost|, mean): {names}", file=log)
    return {"settings": asdict(settings), "maps": out}


def merge_reports(reports: Sequence[dict]) -> tuple[dict[str, MapStats], AdaptiveSettings]:
    """Merge the JSON reports of disjoint scene ranges (same settings) into one."""
    settings = {json.dumps(r["settings"], sort_keys=True) for r in reports}
    if len(settings) != 1:
        raise ValueError("reports were made with different adaptive settings")
    merged: dict[str, MapStats] = {}
    for r in reports:
        for name, s in r["maps"].items():
            fields_ = {k: s[k] for k in MapStats.__dataclass_fields__}
            fields_["worst"] = [tuple(w) for w in fields_["worst"]]
            st = MapStats(**fields_)
            if name in merged:
                merged[name].merge(st)
            else:
                merged[name] = st
    return merged, AdaptiveSettings(**reports[0]["settings"])
