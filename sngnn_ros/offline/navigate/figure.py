"""One episode of `sngnn navigate` drawn: the replayed crowd and each layer's robot path.

Top view of the episode's time window in the sequence's frame: every other
pedestrian's track over the window (grey, a dot where they were when it
began, a ring where they were at its end), the group pairs among them (dotted),
the replaced walker's own walk (black, dashed) and the robot's path of each
layer at one cost factor (a colour each), start and goal marked.
Needs matplotlib (the ``viz`` extra), imported only here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .episodes import Crowd
from .run import WALKER

__all__ = ["draw_episode"]

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _crowd(ax: Any, crowd: Crowd, walker: int, k0: int, k1: int) -> None:
    """The other pedestrians' tracks from annotation step k0 to k1."""
    for r in range(len(crowd.ids)):
        if r == walker:
            continue
        xy = crowd.xy[r, k0:k1 + 1]
        seen = np.isfinite(xy[:, 0])
        if not seen.any():
            continue
        ax.plot(xy[seen, 0], xy[seen, 1], color="0.6", lw=1.0)
        first, last = xy[np.flatnonzero(seen)[0]], xy[np.flatnonzero(seen)[-1]]
        ax.plot(*first, "o", color="0.5", ms=3)
        ax.plot(*last, "o", mfc="none", color="0.5", ms=6)
    for a, b in crowd.groups:
        if walker in (a, b):
            continue
        ends = crowd.xy[[a, b], k0]
        if np.isfinite(ends).all():
            ax.plot(ends[:, 0], ends[:, 1], ":", color="0.4", lw=0.8)


def draw_episode(kept: dict[str, Any], crowd: Crowd, factor: float, output: str | Path,
                 *, dpi: int = 120) -> Path:
    """Draw the paths `run_benchmark` kept (at cost factor `factor`) over `crowd`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ep, paths = kept["episode"], kept["paths"]
    fig = Figure(figsize=(6.4, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    k1 = ep["start"] + 2 * ep["steps"]
    _crowd(ax, crowd, ep["walker"], ep["start"], k1)
    walk = np.asarray(paths[WALKER])
    ax.plot(walk[:, 0], walk[:, 1], "k--", lw=1.5, label="the walker (replaced)")
    suffix = f"@{factor:g}"
    mine = [(k[:-len(suffix)], v) for k, v in paths.items() if k.endswith(suffix)]
    for (name, xy), colour in zip(mine, COLOURS, strict=False):
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.8, label=f"{name}, W = {factor:g}")
    ax.plot(*ep["start_xy"], "k^", ms=8, label="start")
    ax.plot(*ep["goal_xy"], "k*", ms=11, label="goal")
    route = np.array([ep["start_xy"], ep["goal_xy"]])
    mid, half = route.mean(axis=0), 0.5 * float(np.ptp(route, axis=0).max()) + 4.0
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{ep['folder']}, person {ep['person']}: others' tracks over "
                 f"{2 * ep['steps'] * crowd.dt:.1f} s (dot: start, ring: end)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = Path(output)
    fig.savefig(out, dpi=dpi)
    return out
