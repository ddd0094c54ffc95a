"""`sngnn navigate`'s run: load the sequences, drive every episode with every layer at every
cost factor, summarise per sequence and overall with bootstrap intervals, format the table.

Three pieces (set up, loop, report): `load`, `run_benchmark`, `summarise` / `format_table`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..walkers import OBSMAT, folders, read_obsmat
from .episodes import (
    Crowd,
    Episode,
    EpisodeRule,
    crowd_of,
    episodes,
    read_groups,
    record_key,
)
from .layers import Layer, SocialMap
from .metrics import METRICS, bootstrap_mean, episode_metrics
from .planner import PlannerSettings
from .pool import run_items
from .simulate import SimSettings, simulate, walker_trajectory
from .timing import TALLY, merge

__all__ = ["DEFAULT_FACTORS", "WALKER", "BenchSettings", "format_table", "load",
           "join_runs", "join_shards", "pick", "run_benchmark", "select", "summarise"]

DEFAULT_FACTORS = (1.0, 3.0, 8.0, 20.0)
WALKER = "walker"  # the human row: the replaced walker's own walk


@dataclass(frozen=True)
class BenchSettings:
    rule: EpisodeRule = field(default_factory=EpisodeRule)
    sim: SimSettings = field(default_factory=SimSettings)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    episodes: int = 0  # at most this many episodes, spread over the sequences (0 = all)
    shard: tuple[int, int] = (0, 1)  # (k, n): only episodes k, k + n, k + 2n, ... of those
    rest: bool = False  # the episodes that `episodes` leaves out instead of those it picks


def load(data: str | Path, rule: EpisodeRule) -> tuple[dict[str, Crowd], list[Episode]]:
    """Each sequence folder's crowd (by name) and all their episodes, sequence by sequence."""
    crowds: dict[str, Crowd] = {}
    eps: list[Episode] = []
    for folder in folders(data):
        crowd = crowd_of(read_obsmat(folder / OBSMAT), read_groups(folder / "groups.txt"),
                         rule.annotation_s)
        crowds[folder.name] = crowd
        eps.extend(episodes(crowd, rule, folder.name))
    return crowds, eps


def pick(eps: Sequence[Episode], cap: int, rest: bool = False) -> list[Episode]:
    """At most `cap` episodes evenly spaced through `eps` (every sequence in proportion); with
    `rest`, the others of `eps` (none when `cap` takes them all), in their order."""
    if cap <= 0 or cap >= len(eps):
        return [] if rest else list(eps)
    picked = np.unique(np.linspace(0, len(eps) - 1, cap).round()).astype(int)
    chosen = np.zeros(len(eps), bool)
    chosen[picked] = True
    return [ep for ep, c in zip(eps, chosen, strict=True) if c != rest]


def select(data: str | Path, settings: BenchSettings
           ) -> tuple[dict[str, Crowd], list[Episode], list[Episode]]:
    """The crowds (by sequence), every episode of the rule, and this run's: at most
    ``settings.episodes`` spread over them (`pick`; with ``settings.rest`` the others), then
    shard k of n (``settings.shard``)."""
    crowds, all_eps = load(data, settings.rule)
    k, n_shards = settings.shard
    return crowds, all_eps, pick(all_eps, settings.episodes, settings.rest)[k::n_shards]


def _episode(ep: Episode, crowd: Crowd, maps: Sequence[SocialMap], factors: Sequence[float],
             settings: BenchSettings) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The records of one episode (the walker's first; a layer without a map once: its path
    is the same at every factor) and its paths (key 'LAYER@W')."""
    key = ep.key()
    walk = walker_trajectory(ep, crowd, settings.sim)
    records = [key | {"layer": WALKER, "factor": None} | episode_metrics(walk, ep, crowd)]
    paths = {WALKER: walk.xy.tolist()}
    for social in maps:
        once = getattr(social.layer, "model", "") == "none"
        for w in factors[:1] if once else factors:
            traj = simulate(ep, crowd, social, replace(settings.planner, factor=w), settings.sim)
            metrics = episode_metrics(traj, ep, crowd)
            for v in factors if once else (w,):
                records.append(key | {"layer": social.layer.name, "factor": v} | metrics)
                paths[f"{social.layer.name}@{v:g}"] = traj.xy.tolist()
    return records, {"episode": asdict(ep), "paths": paths}


class _Context:
    """A worker's crowds (by sequence) and maps (the layers', then any made ones)."""

    def __init__(self, data: str, rule: EpisodeRule, layers: Sequence[str],
                 made: Sequence[SocialMap] = ()) -> None:
        self.crowds = {folder.name: crowd_of(read_obsmat(folder / OBSMAT),
                                             read_groups(folder / "groups.txt"),
                                             rule.annotation_s) for folder in folders(data)}
        self.maps = [SocialMap(Layer.parse(spec)) for spec in layers] + list(made)

    def close(self) -> None:
        for social in self.maps:
            social.close()


def _drive(context: _Context, job: tuple[Episode, Sequence[float], BenchSettings]
           ) -> tuple[list[dict[str, Any]], dict[str, Any], dict[str, Any]]:
    """`_episode`'s records and paths, and where its time went (`timing.Tally.take`)."""
    ep, factors, settings = job
    return _episode(ep, context.crowds[ep.folder], context.maps, factors, settings) \
        + (TALLY.take(),)


def run_benchmark(data: str | Path, layers: Sequence[Layer], factors: Sequence[float],
                  settings: BenchSettings = BenchSettings(),
                  progress: Callable[[int, int, list[dict[str, Any]]], None] | None = None,
                  keep: int = 0, maps: Sequence[SocialMap] = (), jobs: int = 1,
                  quiet: bool = False) -> dict[str, Any]:
    """One record per (episode, layer, factor) and one per episode for the walker; the paths
    of episode number `keep` (for `figure.draw_episode`). `progress(done, total, records)`
    after each episode. `maps`: made maps to run after the layers' (anything with
    `SocialMap`'s layer.name, start, costs and close, e.g. a diagnostic's), closed here;
    only in this process. `jobs`: processes (`pool.run_items`: the same records)."""
    if maps and jobs > 1:
        raise ValueError("made maps run in this process only: jobs 1")
    _, all_eps, eps = select(data, settings)
    t0 = time.monotonic()

    def report(done: dict[int, Any]) -> None:
        if progress is not None:
            progress(len(done), len(eps), [r for i in sorted(done) for r in done[i][0]])

    TALLY.take()  # what this process tallied before (a run in it) is not this run's
    out = run_items([(ep, tuple(factors), settings) for ep in eps], _Context,
                    (str(data), settings.rule, [layer.name for layer in layers], tuple(maps)),
                    _drive, jobs, report, quiet)
    return {"data": str(data), "settings": asdict(settings), "episodes_available": len(all_eps),
            "episodes": len(eps), "layers": [layer.name for layer in layers],
            "factors": list(factors), "shard": list(settings.shard), "jobs": jobs,
            "seconds": time.monotonic() - t0, "records": [r for mine, _, _ in out for r in mine],
            "kept": out[keep][1] if 0 <= keep < len(out) else {},
            "timings": merge([spent for _, _, spent in out])}


def join_shards(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The `run_benchmark` results (or partial ones) of one run's shards, shard k of n holding
    episodes k, k + n, ... of the run's list, as one result in the list's order."""
    first = parts[0]
    for part in parts[1:]:
        if any(part.get(key) != first.get(key) for key in ("data", "layers", "factors")):
            raise ValueError("--from: the shards are of different runs (data, layers, factors)")
    shards = sorted(_shard(p) for p in parts)
    n = shards[0][1]
    if shards != [(k, n) for k in range(n)]:
        raise ValueError(f"--from: expected the shards 0/{n} .. {n - 1}/{n} once each, "
                         f"got {', '.join(f'{k}/{m}' for k, m in shards)}")
    by_shard = {_shard(p)[0]: _by_episode(p["records"]) for p in parts}
    records: list[dict[str, Any]] = []
    for i in range(max(len(eps) for eps in by_shard.values())):
        for k in range(n):  # episode i * n + k of the run
            if i < len(by_shard[k]):
                records.extend(by_shard[k][i])
    return first | {"records": records, "episodes": sum(p["episodes"] for p in parts),
                    "seconds": max(p.get("seconds", math.nan) for p in parts),
                    "timings": merge([p.get("timings") for p in parts]),
                    "partial": any(p.get("partial", False) for p in parts), "shard": [0, 1],
                    "kept": next((p["kept"] for p in parts if p.get("kept")), {})}


def join_runs(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Saved results joined: the shards of each run (`join_shards`, by its layers and
    factors), then the runs of different layers, or of the same layers at other factors,
    side by side, which must hold the same episodes (the walker's records of the first are
    kept)."""
    runs: dict[tuple[tuple[str, ...], tuple[float, ...]], list[dict[str, Any]]] = {}
    for part in parts:
        key = (tuple(part.get("layers") or ()), tuple(part.get("factors") or ()))
        runs.setdefault(key, []).append(part)
    whole = [group[0] if len(group) == 1 else join_shards(group) for group in runs.values()]
    if len(whole) == 1:
        return whole[0]
    first = whole[0]
    episodes = [_by_episode(run["records"]) for run in whole]
    keys = [[record_key(ep[0]) for ep in eps] for eps in episodes]
    for run, k in zip(whole[1:], keys[1:], strict=True):
        if k != keys[0] or run.get("data") != first.get("data"):
            raise ValueError("--from: runs of other layers must hold the same episodes of "
                             "the same data (the same --episodes and --shard)")
    records: list[dict[str, Any]] = []
    for i in range(len(keys[0])):
        records.extend(episodes[0][i])
        for eps in episodes[1:]:
            records.extend(r for r in eps[i] if r["layer"] != WALKER)
    layers = [name for run in whole for name in run.get("layers", [])]
    factors = sorted({float(w) for run in whole for w in run.get("factors", [])})
    return first | {"records": records, "layers": list(dict.fromkeys(layers)),
                    "factors": factors,
                    "seconds": sum(run.get("seconds", math.nan) for run in whole),
                    "timings": merge([run.get("timings") for run in whole]),
                    "partial": any(run.get("partial", False) for run in whole)}


def _shard(part: dict[str, Any]) -> tuple[int, int]:
    """(k, n) of a saved result (a whole run: (0, 1))."""
    k, n = part.get("shard", (0, 1))
    return int(k), int(n)


def _by_episode(records: Sequence[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """Records grouped by episode, in order (an episode's records are consecutive)."""
    groups: list[list[dict[str, Any]]] = []
    last = None
    for r in records:
        key = record_key(r)
        if key != last:
            groups.append([])
            last = key
        groups[-1].append(r)
    return groups


def _rows(records: Sequence[dict[str, Any]]) -> list[tuple[str, float | None]]:
    seen: dict[tuple[str, float | None], None] = {}
    for r in records:
        seen.setdefault((r["layer"], r["factor"]), None)
    return [k for k in seen if k[0] != WALKER] + [k for k in seen if k[0] == WALKER]


def summarise(records: Sequence[dict[str, Any]],
              metrics: Sequence[str] = METRICS) -> list[dict[str, Any]]:
    """Per (layer, factor), per sequence (a room task's kind) and overall ('all'): n and each
    metric's (mean, low, high) over episodes (`bootstrap_mean`)."""
    out = []
    for layer, factor in _rows(records):
        mine = [r for r in records if r["layer"] == layer and r["factor"] == factor]
        for folder in [*sorted({r["folder"] for r in mine}), "all"]:
            sel = [r for r in mine if folder in ("all", r["folder"])]
            out.append({"layer": layer, "factor": factor, "folder": folder, "n": len(sel),
                        **{m: bootstrap_mean([r[m] for r in sel]) for m in metrics}})
    return out


COLUMNS = (("success", "success %", 100.0), ("time_to_goal", "time s", 1.0),
           ("spl", "SPL", 1.0), ("stalled_s", "stalled s", 1.0),
           ("min_dist", "min dist m", 1.0), ("within_0.5", "<0.5 m %", 100.0),
           ("within_1.2", "<1.2 m %", 100.0), ("group_passes", "group passes", 1.0),
           ("jerk", "jerk m/s3", 1.0))


def _cell(value: tuple[float, float, float], scale: float) -> str:
    mean, lo, hi = (scale * v for v in value)
    digits = 1 if scale == 100.0 or abs(mean) >= 10 else 2
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def format_table(summary: Sequence[dict[str, Any]], folder: str = "all",
                 columns: Sequence[tuple[str, str, float]] = COLUMNS) -> str:
    """A Markdown table of `summary`'s rows for one sequence (or 'all'): mean [95 % CI]."""
    head = ["layer", "factor", "n", *[c[1] for c in columns]]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for row in summary:
        if row["folder"] != folder:
            continue
        factor = "—" if row["factor"] is None else f"{row['factor']:g}"
        cells = [row["layer"], factor, str(row["n"]),
                 *[_cell(row[key], scale) for key, _, scale in columns]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
