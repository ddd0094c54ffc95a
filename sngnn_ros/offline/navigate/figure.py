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

__all__ = ["draw_curves", "draw_episode", "draw_room_task"]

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


LABELS = {"crosses": "% of the tasks whose path crosses an interaction",
          "crosses_people": "% of the tasks whose path passes between two interacting people"}


def draw_curves(summary: list[dict[str, Any]], output: str | Path, folder: str = "all",
                metrics: tuple[str, str] = ("within_1.2", "within_0.5"), *,
                dpi: int = 120) -> Path:
    """The trade-off curves of `run.summarise`'s rows for one sequence (or 'all'): SPL against
    each of `metrics` (the time within 1.2 m and within 0.5 m of anyone; for rooms the
    crossings), one line per layer through its cost factors, the walker a point; bars: the
    bootstrap 95 % intervals."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [r for r in summary if r["folder"] == folder]
    layers = list(dict.fromkeys(r["layer"] for r in rows))
    fig = Figure(figsize=(9.6, 4.2))
    FigureCanvasAgg(fig)
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(1, 2, i + 1)
        for name, colour in zip(layers, ("k", *COLOURS), strict=False):
            mine = [r for r in rows if r["layer"] == name]
            x = np.array([r["spl"] for r in mine])
            y = 100 * np.array([r[metric] for r in mine])
            ax.errorbar(x[:, 0], y[:, 0], xerr=np.abs(x[:, 1:].T - x[:, 0]),
                        yerr=np.abs(y[:, 1:].T - y[:, 0]), color=colour, marker="o", ms=4,
                        lw=1.2, capsize=2, label=name if name != WALKER else "the walker")
            for r, xi, yi in zip(mine, x[:, 0], y[:, 0], strict=True):
                if r["factor"] is not None:
                    ax.annotate(f"{r['factor']:g}", (xi, yi), fontsize=6,
                                xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel("SPL (higher: reaches the goal on a shorter path)")
        ax.set_ylabel(LABELS[metric] if metric in LABELS
                      else f"% of the time within {metric.split('_')[1]} m of anyone")
        ax.grid(alpha=0.3)
    fig.axes[0].legend(fontsize=7)
    fig.suptitle(f"{folder}: each layer through its cost factors W (labels); mean and 95 % "
                 "interval over episodes", fontsize=9)
    fig.tight_layout()
    out = Path(output)
    fig.savefig(out, dpi=dpi)
    return out


def draw_room_task(kept: dict[str, Any], scene: Any, factor: float, output: str | Path,
                   *, dpi: int = 120) -> Path:
    """Draw the paths `room_run.run_rooms` kept (at cost factor `factor`) in the task's room:
    the walls, the people (a dot and the way they face), the objects (squares), the
    interactions (solid between people, dashed to an object), the task's pair (thick) and
    each layer's path (a colour each), start and goal marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .rooms import PEOPLE, RoomWorld

    task, paths = kept["task"], kept["paths"]
    world = RoomWorld(scene)
    fig = Figure(figsize=(6.4, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(scene.room[:, 0], scene.room[:, 1], color="0.3", lw=2.0)
    for s in world.segments:
        (x0, y0), (x1, y1) = s.p, s.q
        ax.plot([x0, x1], [y0, y1], "-" if s.kind == PEOPLE else "--", color="0.5", lw=1.0)
    pair = [e for e in scene.humans + scene.objects if e.id in _pair_ids(task["task"])]
    if len(pair) == 2:
        ax.plot([pair[0].x, pair[1].x], [pair[0].y, pair[1].y], color="k", lw=2.5,
                alpha=0.35, label=f"the task's pair ({task['folder']})")
    for e in scene.humans:
        ax.add_patch(_disc(e.x, e.y, 0.2))
        ax.arrow(e.x, e.y, 0.35 * np.cos(e.yaw), 0.35 * np.sin(e.yaw), width=0.02,
                 color="0.2", length_includes_head=True)
    for e in scene.objects:
        ax.plot(e.x, e.y, "s", color="tab:brown", ms=9, alpha=0.7)
    suffix = f"@{factor:g}"
    mine = [(k[:-len(suffix)], v) for k, v in paths.items() if k.endswith(suffix)]
    for (name, xy), colour in zip(mine, ("k", *COLOURS), strict=False):
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.8, label=f"{name}, W = {factor:g}")
    ax.plot(*task["start_xy"], "k^", ms=8, label="start")
    ax.plot(*task["goal_xy"], "k*", ms=11, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"SocNav1 scene {task['task'].split('/')[0]}: people (arrow: facing), objects "
                 "(squares), interactions (lines)", fontsize=8)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = Path(output)
    fig.savefig(out, dpi=dpi)
    return out


def _pair_ids(task: str) -> set[int]:
    """The two entity ids of a task's name ('IDENTIFIER/A-B')."""
    a, b = task.rsplit("/", 1)[1].split("-")
    return {int(a), int(b)}


def _disc(x: float, y: float, r: float) -> Any:
    from matplotlib.patches import Circle

    return Circle((x, y), r, color="0.6", alpha=0.6)
