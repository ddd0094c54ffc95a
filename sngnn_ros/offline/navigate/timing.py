"""Where `sngnn navigate`'s time goes (``--timings``): seconds per layer and part.

Each process keeps one `Tally`, `TALLY`. A robot run names its layer (`Tally.layer`),
and each period of it adds to that layer's parts:

- ``map``: the layer's map (`SocialMap.costs`), of which ``scorer`` is the scorer's own
  time (`MapResult.compute_s`: the adaptive refinement and the network, or the
  Gaussians) and the rest the scene, the grid and the cost shaping around it;
- ``plan costs``: Nav2's reading of the map and the cell costs (`planner.social_layer`,
  `planner.cell_costs`, `planner.nearest_passable`);
- ``plan search``: the least-cost path (`planner.plan_path`);
- ``run``: the whole robot run (the map, the plan, the drive and the crowd's lookup), so
  the rest of it is what neither part holds;

and counts ``periods``, ``maps`` and ``poses`` (what the network scored). A work
function returns `Tally.take` with an item's records, so a run on N processes adds up
the same parts as one process (the seconds, of course, are each run's own).
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager

__all__ = ["PARTS", "TALLY", "Tally", "format_timings", "merge"]

PARTS = ("run", "map", "scorer", "plan costs", "plan search")


class Tally:
    """Seconds and counts per layer in this process (the module docstring)."""

    def __init__(self) -> None:
        self._by: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
        self._layer = ""

    @contextmanager
    def layer(self, name: str) -> Iterator[None]:
        """One robot run of layer `name`: its parts add to that layer; times the run."""
        before, self._layer = self._layer, name
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add("run", time.perf_counter() - t0)
            self.count("runs")
            self._layer = before

    @contextmanager
    def part(self, part: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(part, time.perf_counter() - t0)

    def add(self, part: str, seconds: float) -> None:
        self._by[self._layer][part] += seconds

    def count(self, what: str, n: float = 1) -> None:
        self._by[self._layer][what] += n

    def take(self) -> dict[str, dict[str, float]]:
        """What was tallied since the last take (plain dicts), and start again."""
        out = {name: dict(parts) for name, parts in self._by.items()}
        self._by.clear()
        return out


TALLY = Tally()


def merge(tallies: Sequence[Mapping[str, Mapping[str, float]] | None]
          ) -> dict[str, dict[str, float]]:
    """The sum of several `Tally.take` results (items, processes, shards); None skipped."""
    out: dict[str, dict[str, float]] = {}
    for tally in tallies:
        for name, parts in (tally or {}).items():
            mine = out.setdefault(name, {})
            for part, v in parts.items():
                mine[part] = mine.get(part, 0.0) + v
    return out


def format_timings(timings: Mapping[str, Mapping[str, float]], wall_s: float,
                   jobs: int) -> str:
    """A Markdown table of where the time went, one row per layer, and the pool's use of
    its processes (the seconds of every robot run against the wall time × `jobs`)."""
    head = ("| layer | runs | periods | ms per period | map ms | of it scorer ms | poses per "
            "map | plan costs ms | plan search ms | rest ms | share of all |")
    rows = [head, "| " + " | ".join(["---"] * 11) + " |"]
    total = sum(t.get("run", 0.0) for t in timings.values())
    for name, t in timings.items():
        periods, maps = max(t.get("periods", 0.0), 1.0), t.get("maps", 0.0)
        per = {p: 1000.0 * t.get(p, 0.0) / periods for p in PARTS}
        rest = per["run"] - per["map"] - per["plan costs"] - per["plan search"]
        poses = f"{t.get('poses', 0.0) / maps:.0f}" if maps else "—"
        rows.append(
            f"| {name} | {t.get('runs', 0.0):.0f} | {t.get('periods', 0.0):.0f} | "
            f"{per['run']:.1f} | {per['map']:.1f} | {per['scorer']:.1f} | {poses} | "
            f"{per['plan costs']:.1f} | {per['plan search']:.1f} | {rest:.1f} | "
            f"{100.0 * t.get('run', 0.0) / total if total else 0.0:.0f} % |")
    use = total / (wall_s * jobs) if wall_s > 0 and jobs > 0 else float("nan")
    rows.append("")
    rows.append(f"(ms per period: per map-plan-drive period of the layer's robot runs, "
                f"summed over its factors; the robot runs took {total:.0f} s of process "
                f"time in {wall_s:.0f} s of wall time on {jobs} process(es): "
                f"{100.0 * use:.0f} % of them)")
    return "\n".join(rows)

