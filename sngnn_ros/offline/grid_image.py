"""Draw the OccupancyGrid the estimator node publishes for a scene, the way a map viewer does.

The grid is made by the node's own code path without ROS: the node's
parameters (`EstimatorConfig`, its defaults unless given: an 8 m × 8 m grid at
0.05 m centred on the robot, the robot's heading at every cell, adaptive
evaluation, costs capped at ``max_cost``, cells outside the room unknown),
`grid_for` and `map_job` as the node calls them, an in-process scorer and
`Costmap.capped`, i.e. the cost array that ``costmap_to_occupancy_grid`` puts
into the message. The picture shows that array as RViz's Map display and
Nav2's costmap tools show an OccupancyGrid: cost 0 white to 100 black, unknown
(−1) in its own colour, the map frame's +x to the right and +y up. The scene
is placed with the robot at the origin of the map frame, facing +x.

Needs matplotlib (the ``viz`` extra); it is imported only when drawing.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import Costmap
from ..estimator.bounds import Bounds, learned_room
from ..estimator.estimation import map_job, published
from ..estimator.node_config import EstimatorConfig
from ..estimator.pipeline import grid_for
from ..estimator.scorer import make_scorer
from .heatmap import read_scene_line

__all__ = ["UNKNOWN_RGB", "draw_published_grid", "grid_rgb", "published_costmap"]

UNKNOWN_RGB = (0.44, 0.62, 0.66)  # cells of cost -1 (outside the room): a muted teal


def published_costmap(scene_path: str | Path, index: int = 0, model: str | None = None,
                      config: EstimatorConfig | None = None) -> Costmap:
    """The costmap the node publishes for scene `index`, robot at the origin facing +x.

    `model`: a checkpoint path, or None for the shipped model.
    """
    from ..core.resources import default_model_path

    cfg = config if config is not None else EstimatorConfig()
    given = read_scene_line(scene_path, index).scene
    # the room as the node gives it to the network (a polygon traced on a map: docs/rooms.md)
    scene = replace(given, room=learned_room(given.room, Bounds.of(cfg)))
    robot = (0.0, 0.0, 0.0)
    grid = grid_for(cfg, robot, None, given.room)
    scorer = make_scorer(model or str(default_model_path()), cfg.chunk, cfg.threads or None,
                         in_process=True, nearest=cfg.nearest)
    try:
        result = scorer.costmap(map_job(("picture", index), scene, grid, cfg, robot,
                                        given.room if scene.room is not given.room else None))
    finally:
        scorer.close()
    return published(result.costmap, cfg)


def grid_rgb(cost: NDArray[np.int8]) -> NDArray[np.float32]:
    """(height, width, 3) colours of OccupancyGrid costs: 0..100 white to black, -1 unknown."""
    c = np.asarray(cost)
    if c.size and (c.min() < -1 or c.max() > 100):
        raise ValueError("costs must be -1..100")
    grey = (1.0 - np.clip(c, 0, 100).astype(np.float32) / 100.0)[..., None]
    rgb = np.repeat(grey, 3, axis=-1)
    rgb[c < 0] = UNKNOWN_RGB
    return rgb


def draw_published_grid(scene_path: str | Path, output: str | Path, index: int = 0,
                        model: str | None = None, config: EstimatorConfig | None = None,
                        *, dpi: int = 120) -> Path:
    """Draw `published_costmap` of scene `index` to a PNG; returns the path written."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import FancyArrow, Patch
    except ImportError as exc:
        raise ImportError(
            "drawing needs matplotlib: pip install matplotlib / the viz extra "
            "(pip install 'sngnn_ros[viz]')"
        ) from exc

    cfg = config if config is not None else EstimatorConfig()
    cm = published_costmap(scene_path, index, model, cfg)
    g = cm.grid
    fig = Figure(figsize=(6.4, 6.0), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x1 = g.origin_x + g.width * g.resolution
    y1 = g.origin_y + g.height * g.resolution
    # OccupancyGrid rows run along +y and columns along +x (index = row * width + col)
    ax.imshow(grid_rgb(cm.cost), origin="lower", extent=(g.origin_x, x1, g.origin_y, y1),
              interpolation="nearest")
    ax.add_patch(FancyArrow(0.0, 0.0, 0.5, 0.0, width=0.06, head_width=0.24, head_length=0.18,
                            length_includes_head=True, color="#d62728", zorder=3))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map frame)")
    ax.set_ylabel("y [m]")
    inside = cm.cost[cm.inside]
    ax.set_title(f"published social_costmap: {g.width} × {g.height} cells at {g.resolution:g} m, "
                 f"{cfg.evaluation}\n{Path(scene_path).name} [{index}], highest cost "
                 f"{int(inside.max()) if inside.size else 0} (max_cost {cfg.max_cost})",
                 fontsize=10)
    fig.legend(handles=[Patch(facecolor="white", edgecolor="black", label="cost 0"),
                        Patch(facecolor="black", label=f"cost {cfg.max_cost}"),
                        Patch(facecolor=UNKNOWN_RGB, label="unknown (-1): outside the room"),
                        Patch(facecolor="#d62728", label="robot, facing +x")],
               loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
