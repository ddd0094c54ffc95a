"""The picture of issue 24: the same two people in a corridor, standing and walking.

Two panels side by side, each the compliance heat map the node would publish
(the shipped GAT by default, mean over 8 robot headings at every cell, the
exact evaluation): left, the two people standing, facing where they walk;
right, the same people walking (velocities known, scored through
`sngnn_ros.core.motion.with_predictions` with the node's default motion
settings). Top view in the scene's frame (REP 103): x to the right, y up.

    python -m sngnn_ros.offline.walking_figure -o docs/images/walking.png

Needs matplotlib (the ``viz`` extra).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from ..core.engine import ComplianceEstimator
from ..core.motion import Motion, with_predictions
from ..core.scene import Entity, Scene

__all__ = ["corridor_pair", "draw_walking_figure", "pair_maps"]

CORRIDOR = (10.0, 4.0)  # [m] length (x) and width (y) of the corridor
HUMAN_RADIUS = 0.25  # [m] drawn size of a person
DEFAULT_MOTION = Motion()  # the node's defaults


def corridor_pair() -> Scene:
    """Two people walking towards each other along a corridor, a little off its axis:
    one at 1.3 m/s towards +x, one at 1.0 m/s towards -x (velocities set)."""
    lx, ly = CORRIDOR
    room = [(-lx / 2, -ly / 2), (lx / 2, -ly / 2), (lx / 2, ly / 2), (-lx / 2, ly / 2)]
    people = (Entity(1, -2.0, 0.6, 0.0, 1.3, 0.0), Entity(2, 2.0, -0.6, math.pi, -1.0, 0.0))
    return Scene(people, (), (), room)


def pair_maps(estimator: ComplianceEstimator, motion: Motion = DEFAULT_MOTION,
              resolution: float = 0.05, headings: int = 8
              ) -> tuple[GridGeometry, NDArray[np.float32], NDArray[np.float32]]:
    """The grid over the corridor and the compliance (height, width) of the pair standing
    (velocities removed) and walking (through `with_predictions`)."""
    walking = corridor_pair()
    standing = Scene(tuple(Entity(e.id, e.x, e.y, e.yaw) for e in walking.humans), (), (),
                     walking.room)
    lx, ly = CORRIDOR
    grid = GridGeometry.centred(0.0, 0.0, lx, ly, resolution)
    policy = HeadingPolicy.around(headings, "mean")
    still = compute_costmap(estimator, standing, grid, policy).compliance
    moving = compute_costmap(estimator, with_predictions(walking, motion), grid,
                             policy).compliance
    return grid, still, moving


def _panel(ax: Any, grid: GridGeometry, comp: NDArray[np.float32], scene: Scene,
           walking: bool, title: str, cmap: Any) -> Any:
    from matplotlib.patches import Circle, FancyArrow

    x0, y0 = grid.origin_x, grid.origin_y
    extent = (x0, x0 + grid.width * grid.resolution, y0, y0 + grid.height * grid.resolution)
    im = ax.imshow(np.ma.masked_invalid(comp), origin="lower", extent=extent, cmap=cmap,
                   vmin=0.0, vmax=1.0, interpolation="nearest")
    for e in scene.humans:
        ax.add_patch(Circle((e.x, e.y), HUMAN_RADIUS, facecolor="#f2f2f2", edgecolor="black",
                            lw=1.2, zorder=5))
        ax.add_patch(FancyArrow(e.x, e.y, 0.45 * math.cos(e.yaw), 0.45 * math.sin(e.yaw),
                                width=0.04, head_width=0.16, head_length=0.12,
                                length_includes_head=True, color="black", zorder=6))
        if walking:
            ax.add_patch(FancyArrow(e.x, e.y, e.vx, e.vy, width=0.05, head_width=0.2,
                                    head_length=0.15, length_includes_head=True,
                                    color="#e7298a", zorder=4))
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return im


def draw_walking_figure(output: str | Path, model: str | None = None,
                        motion: Motion = DEFAULT_MOTION, resolution: float = 0.05,
                        dpi: int = 110) -> Path:
    """Draw the standing / walking pair (see the module docstring) to a PNG; returns its path."""
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError("the figure needs matplotlib: pip install 'sngnn_ros[viz]'") from exc
    est = ComplianceEstimator.load(model)
    grid, still, moving = pair_maps(est, motion, resolution)
    scene = corridor_pair()
    fig = Figure(figsize=(11.0, 3.0), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    cmap = matplotlib.colormaps["viridis"]
    axes = fig.subplots(1, 2)
    _panel(axes[0], grid, still, scene, False, "standing (no velocity): today's map", cmap)
    im = _panel(axes[1], grid, moving, scene, True,
                f"walking 1.3 / 1.0 m/s (magenta: 1 s), horizon {motion.horizon_s:g} s, "
                f"{motion.steps} step{'s' if motion.steps > 1 else ''}", cmap)
    cbar = fig.colorbar(im, ax=list(axes), shrink=0.9)
    cbar.set_label("compliance, mean of 8 headings")
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sngnn_ros.offline.walking_figure",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", required=True, help="PNG to write")
    ap.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    ap.add_argument("--resolution", type=float, default=0.05, help="[m/cell]")
    args = ap.parse_args(argv)
    print(f"wrote {draw_walking_figure(args.output, args.model, resolution=args.resolution)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
