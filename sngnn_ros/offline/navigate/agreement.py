"""Whether a layer's run through ROS agrees with its in-process run (`sngnn navigate --ros`).

Per metric, over the episodes both runs drove (the same episodes, factor by factor):
each run's mean and bootstrap 95 % interval (`bootstrap_mean`), the mean of the
per-episode differences (ROS minus in-process) with its own bootstrap interval, and
``agree``: each run's mean lies within the other's interval (the issue's "within
their intervals"). The paired difference is the stricter reading: an interval that
excludes 0 resolves a difference the two separate intervals may not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .episodes import record_key
from .metrics import bootstrap_mean

__all__ = ["COMPARED", "ROOM_COMPARED", "agreement", "format_agreement", "format_means"]

#: the metrics compared (success as a share; time to goal over the runs both reached)
COMPARED = ("success", "time_to_goal", "path_length", "spl", "stalled_s", "min_dist",
            "within_0.5", "within_1.2", "group_passes", "jerk")
#: the same for room tasks: the crossings and the o-space instead of group passes
ROOM_COMPARED = ("success", "time_to_goal", "path_length", "spl", "stalled_s", "min_dist",
                 "within_0.5", "within_1.2", "crosses", "crosses_people", "crosses_object",
                 "o_space", "jerk")
_PERCENT = {"success", "within_0.5", "within_1.2", "crosses", "crosses_people",
            "crosses_object", "o_space"}


def _by_episode(records: Sequence[dict[str, Any]], layer: str, factor: float
                ) -> dict[tuple, dict[str, Any]]:
    return {record_key(r): r for r in records
            if r["layer"] == layer and r["factor"] == factor}


def _inside(x: float, interval: tuple[float, float, float]) -> bool:
    return interval[1] - 1e-12 <= x <= interval[2] + 1e-12


def agreement(records: Sequence[dict[str, Any]], offline: str, ros: str, factor: float,
              metrics: Sequence[str] = COMPARED) -> list[dict[str, Any]]:
    """One row per metric (module docstring) for layers `offline` and `ros` at `factor`."""
    a, b = _by_episode(records, offline, factor), _by_episode(records, ros, factor)
    both = [k for k in a if k in b]
    if not both:
        raise ValueError(f"no episode has both {offline!r} and {ros!r} at factor {factor:g}")
    rows = []
    for m in metrics:
        x = np.array([a[k][m] for k in both], np.float64)
        y = np.array([b[k][m] for k in both], np.float64)
        ia, ib, diff = bootstrap_mean(x), bootstrap_mean(y), bootstrap_mean(y - x)
        ok = all(math.isfinite(v) for v in (*ia, *ib)) and _inside(ia[0], ib) \
            and _inside(ib[0], ia)
        rows.append({"metric": m, "n": len(both), "offline": ia, "ros": ib, "diff": diff,
                     "agree": ok})
    return rows


def _fmt(v: tuple[float, float, float], scale: float) -> str:
    mean, lo, hi = (scale * u for u in v)
    digits = 1 if scale == 100.0 else 3 if max(abs(mean), abs(lo), abs(hi)) < 1 else 2
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def format_agreement(rows: Sequence[dict[str, Any]], offline: str, ros: str) -> str:
    """A Markdown table of `agreement`'s rows (percentages for shares)."""
    lines = [f"| metric | n | {offline} | {ros} | difference | agree |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        scale = 100.0 if r["metric"] in _PERCENT else 1.0
        name = r["metric"] + (" %" if scale == 100.0 else "")
        lines.append(f"| {name} | {r['n']} | {_fmt(r['offline'], scale)} | "
                     f"{_fmt(r['ros'], scale)} | {_fmt(r['diff'], scale)} | "
                     f"{'yes' if r['agree'] else 'no'} |")
    return "\n".join(lines)


def format_means(records: Sequence[dict[str, Any]], layer: str, factor: float,
                 metrics: Sequence[str]) -> str:
    """One line per metric of `layer` at `factor`: mean [bootstrap 95 %], p95 over runs."""
    mine = [r for r in records if r["layer"] == layer and r["factor"] == factor]
    lines = []
    for m in metrics:
        v = np.array([r[m] for r in mine], np.float64)
        mean = bootstrap_mean(v)
        worst = float(np.nanmax(v)) if np.isfinite(v).any() else math.nan
        lines.append(f"  {m}: {_fmt(mean, 1.0)} (largest of a run {worst:.3g})")
    return "\n".join(lines)
