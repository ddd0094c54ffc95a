"""Trade-off curves of `sngnn navigate` compared at equal cost, paired over episodes.

A layer's curve is its points through the planner's cost factors: the mean SPL
(how short the way to the goal, successes only) against the mean of a
clearance metric (e.g. the share of time within 1.2 m of anyone). Two layers
are compared along the SPL axis: at each SPL level both curves reach, the
difference of the metric read off each curve by linear interpolation between
its points (``curve_at``). The interval is a *paired* bootstrap: every
resample draws episodes, and both layers' curves are made from the same
episodes, so what the episodes have in common (a dense crowd, a short walk)
cancels and the difference is resolved far better than by comparing the two
curves' own intervals.

`compare_curves` says, for each SPL level, the mean difference and its 95 %
interval; a layer *dominates* another on a metric where lower is better when
every interval lies below zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .episodes import record_key

__all__ = ["CurveDifference", "compare_curves", "curve_at", "format_differences",
           "levels_between", "paired_table"]

AXIS = "spl"


@dataclass(frozen=True)
class CurveDifference:
    """`metric` of layer `a` minus that of layer `b` at SPL `level`: mean, 95 % interval."""

    a: str
    b: str
    metric: str
    level: float
    mean: float
    low: float
    high: float


def paired_table(records: Sequence[dict[str, Any]], layer: str, metric: str
                 ) -> tuple[list[tuple[str, int, float]], list[float], NDArray[np.float64],
                            NDArray[np.float64]]:
    """The episodes that `layer` ran (their keys), its factors, and (episodes × factors)
    arrays of SPL and of `metric`."""
    mine = [r for r in records if r["layer"] == layer]
    if not mine:
        raise ValueError(f"no records of layer {layer!r}")
    keys = list(dict.fromkeys(record_key(r) for r in mine))
    factors = sorted({float(r["factor"]) for r in mine})
    row = {k: i for i, k in enumerate(keys)}
    col = {w: j for j, w in enumerate(factors)}
    axis = np.full((len(keys), len(factors)), math.nan)
    values = np.full_like(axis, math.nan)
    for r in mine:
        i, j = row[record_key(r)], col[float(r["factor"])]
        axis[i, j], values[i, j] = r[AXIS], r[metric]
    return keys, factors, axis, values


def curve_at(x: NDArray[np.float64], y: NDArray[np.float64], level: float) -> float:
    """The curve through the points (x, y) read at x = `level` by linear interpolation
    between its points in order of x (NaN outside their range)."""
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    if not xs[0] <= level <= xs[-1]:
        return math.nan
    return float(np.interp(level, xs, ys))


def compare_curves(records: Sequence[dict[str, Any]], a: str, b: str, metric: str,
                   levels: Sequence[float] | None = None, samples: int = 1000, seed: int = 0,
                   ratio: bool = False) -> list[CurveDifference]:
    """`metric` of `a` minus `b` (with `ratio`: `a` over `b`) at equal SPL over the episodes
    both ran (module doc).

    `levels`: the SPL levels (default: 0.05 apart, within the range both curves cover in
    the full sample)."""
    ka, _, xa, ya = paired_table(records, a, metric)
    kb, _, xb, yb = paired_table(records, b, metric)
    common = [k for k in ka if k in set(kb)]
    if not common:
        raise ValueError(f"layers {a!r} and {b!r} share no episode")
    ia, ib = [ka.index(k) for k in common], [kb.index(k) for k in common]
    xa, ya, xb, yb = xa[ia], ya[ia], xb[ib], yb[ib]

    def curves(pick: NDArray[np.int64]) -> tuple[NDArray[np.float64], ...]:
        return (np.nanmean(xa[pick], 0), np.nanmean(ya[pick], 0),
                np.nanmean(xb[pick], 0), np.nanmean(yb[pick], 0))

    full = curves(np.arange(len(common)))
    if levels is None:
        lo = max(full[0].min(), full[2].min())
        hi = min(full[0].max(), full[2].max())
        levels = [v for v in np.round(np.arange(0.0, 1.0001, 0.05), 2) if lo <= v <= hi]
    rng = np.random.default_rng(seed)
    resampled = [curves(pick) for pick in rng.integers(0, len(common),
                                                       size=(samples, len(common)))]

    def between(c: tuple[NDArray[np.float64], ...]) -> float:
        ya, yb = curve_at(c[0], c[1], level), curve_at(c[2], c[3], level)
        if not ratio:
            return ya - yb
        return ya / yb if yb > 0 else math.nan

    out = []
    for level in levels:
        mean = between(full)
        boot = [between(c) for c in resampled]
        finite = np.asarray(boot)[np.isfinite(boot)]
        low, high = (np.percentile(finite, [2.5, 97.5]) if len(finite) > 0.95 * samples
                     else (math.nan, math.nan))  # the level falls off too many resamples
        out.append(CurveDifference(a, b, metric, float(level), mean, float(low), float(high)))
    return out


def levels_between(records: Sequence[dict[str, Any]], layer: str, w1: float, w2: float,
                   step: float = 0.05) -> list[float]:
    """The SPL levels `step` apart that `layer`'s mean curve covers between its cost factors
    `w1` and `w2` (the range a comparison is read over, e.g. the people-only Gaussian's
    between W = 3 and W = 8)."""
    _, factors, axis, _ = paired_table(records, layer, AXIS)
    missing = [w for w in (w1, w2) if w not in factors]
    if missing:
        raise ValueError(f"layer {layer!r} has no run at factor {missing[0]:g}")
    means = np.nanmean(axis, axis=0)
    lo, hi = sorted(float(means[factors.index(w)]) for w in (w1, w2))
    return [float(v) for v in np.round(np.arange(0.0, 1.0001, step), 2) if lo <= v <= hi]


def format_differences(diffs: Sequence[CurveDifference], ratio: bool = False) -> str:
    """A markdown table: one row per metric, one column per SPL level, in percentage
    points (with `ratio`: ratios); ``<`` marks an interval wholly below zero (1 for a ratio:
    a lower metric, a better curve), ``>`` one wholly above."""
    levels = sorted({d.level for d in diffs})
    head = "| metric | " + " | ".join(f"SPL {v:.2f}" for v in levels) + " |"
    lines = [head, "|" + " --- |" * (len(levels) + 1)]
    for metric in dict.fromkeys(d.metric for d in diffs):
        at = {d.level: d for d in diffs if d.metric == metric}
        cells = []
        for v in levels:
            d = at.get(v)
            if d is None or not math.isfinite(d.mean):
                cells.append("")
                continue
            if ratio:
                if not math.isfinite(d.low):
                    cells.append(f"{d.mean:.2f} [end]")
                    continue
                mark = "<" if d.high < 1 else ">" if d.low > 1 else ""
                cells.append(f"{mark}{d.mean:.2f} [{d.low:.2f}, {d.high:.2f}]")
                continue
            if not math.isfinite(d.low):  # the curve's end: off it in many resamples
                cells.append(f"{100 * d.mean:+.1f} [end]")
                continue
            mark = "<" if d.high < 0 else ">" if d.low > 0 else ""
            cells.append(f"{mark}{100 * d.mean:+.1f} [{100 * d.low:+.1f}, {100 * d.high:+.1f}]")
        lines.append(f"| {metric} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
