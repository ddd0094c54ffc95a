"""Draw a SocNav1 scene and the model's compliance over its room, like the SNGNN paper's figures.

The picture is a top view in the robot's REP 103 frame, drawn the way the
SocNav1 generator shows a scene: the robot at the origin facing up the page
(+x up), +y (the robot's left) to the left. Each cell of a grid over the room
is coloured by the compliance (1 = nobody disturbed) that the model gives a
robot standing there, with a fixed heading or the worst over several
headings. Data: SocNav1 (Manso, Bachiller, Núñez, Calderita, Faria; CC BY 4.0).

Needs matplotlib (the ``viz`` extra); it is imported only when drawing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry, HeadingPolicy, compute_costmap
from ..core.engine import ComplianceEstimator
from ..core.proxemics import ProxemicsModel
from ..core.scene import LabelledScene, SceneError, from_socnav1
from .evaluate import model_name

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["SceneIndexError", "compliance_grid", "draw_heatmap", "read_scene_line", "scene_grid"]

HUMAN_RADIUS = 0.25  # [m] drawn size of a person (shoulder half-width)
OBJECT_SIDE = 0.5  # [m] drawn side of an object's square
ROBOT_RADIUS = 0.3  # [m] drawn size of the robot
MARGIN = 0.3  # [m] around the room's bounding box
COLORMAP = "viridis"  # perceptually uniform; dark = disturbing, bright = compliant
COLORBAR_LABEL = "compliance (1 = nobody disturbed)"


class SceneIndexError(IndexError, ValueError):
    """A scene index that the file does not have."""


def read_scene_line(path: str | Path, index: int = 0) -> LabelledScene:
    """Scene `index` (0-based, blank lines skipped) of a SocNav1 JSON-lines file."""
    if index < 0:
        raise SceneIndexError(f"scene index must be >= 0, got {index}")
    n = 0
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip():
                continue
            if n == index:
                try:
                    return from_socnav1(json.loads(line))
                except (json.JSONDecodeError, SceneError) as exc:
                    raise SceneError(f"{path}:{lineno}: {exc}") from exc
            n += 1
    raise SceneIndexError(f"{path}: scene index {index} out of range: the file has {n} scenes "
                     f"(valid: 0..{n - 1})" if n else f"{path}: the file has no scenes")


def scene_grid(ls: LabelledScene, resolution: float) -> GridGeometry:
    """A grid over the room's bounding box (and everything in the scene) plus a margin."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be > 0 [m/cell], got {resolution}")
    sc = ls.scene
    pts = [sc.room, np.zeros((1, 2))]
    pts += [np.array([[e.x, e.y]]) for e in sc.humans + sc.objects]
    allp = np.vstack(pts)
    lo = allp.min(axis=0) - MARGIN
    hi = allp.max(axis=0) + MARGIN
    w = max(1, math.ceil((hi[0] - lo[0]) / resolution))
    h = max(1, math.ceil((hi[1] - lo[1]) / resolution))
    return GridGeometry(float(lo[0]), float(lo[1]), resolution, w, h)


def compliance_grid(
    ls: LabelledScene,
    model: Any = None,
    resolution: float = 0.05,
    yaw: float = 0.0,
    headings: int = 0,
) -> tuple[GridGeometry, NDArray[np.float32], float, str]:
    """Compliance over `scene_grid`: (grid, (height, width) NaN outside the room, score at the
    robot's own pose, model name).

    `model`: a checkpoint path, None (the shipped GAT), "proxemics" (the fitted
    baseline), or an already loaded `ComplianceEstimator` / `ProxemicsModel`.
    """
    if headings < 0:
        raise ValueError(f"headings must be >= 0, got {headings}")
    if not math.isfinite(yaw):
        raise ValueError(f"yaw must be finite, got {yaw}")
    if isinstance(model, (ComplianceEstimator, ProxemicsModel)):
        scorer = model
    elif model == "proxemics":
        scorer = ProxemicsModel.load_default()
    else:
        scorer = ComplianceEstimator.load(model)
    policy = HeadingPolicy.around(headings, "min") if headings else HeadingPolicy.fixed(yaw)
    grid = scene_grid(ls, resolution)
    sc = ls.scene
    origin = np.zeros((1, 3))
    if isinstance(scorer, ComplianceEstimator):
        comp = compute_costmap(scorer, sc, grid, policy).compliance
    else:
        centres = grid.cell_centres()
        inside = grid.inside(sc.room)
        flat = np.full(grid.n_cells, np.nan, dtype=np.float32)
        per = [scorer.score(sc, np.column_stack([centres[inside], np.full(inside.sum(), y)]))
               for y in policy.yaws]
        flat[inside] = np.min(per, axis=0) if policy.aggregate == "min" else np.mean(per, axis=0)
        comp = flat.reshape(grid.height, grid.width)
    at_robot = float(scorer.score(sc, origin)[0])
    return grid, comp, at_robot, model_name(scorer)


def _pad_one_cell(comp: NDArray[np.float32]) -> NDArray[np.float32]:
    """For display: give unevaluated cells next to evaluated ones their neighbour's value, so
    the image (clipped to the room polygon) reaches the walls where a cell straddles them."""
    out = comp.copy()
    valid = np.isfinite(comp)
    padded = np.pad(comp, 1, constant_values=np.nan)
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
        shifted = padded[1 + dr : 1 + dr + comp.shape[0], 1 + dc : 1 + dc + comp.shape[1]]
        take = ~np.isfinite(out) & np.isfinite(shifted)
        out[take] = shifted[take]
    out[valid] = comp[valid]
    return out


def _view(x: Any, y: Any) -> tuple[Any, Any]:
    """REP 103 (x forward, y left) -> plot (horizontal, vertical) = (y, x); the y axis is
    drawn increasing to the left, so the picture is the top view with the robot facing up."""
    return y, x


def _draw_scene(ax: Axes, ls: LabelledScene) -> None:
    from matplotlib import patheffects
    from matplotlib.patches import Circle, FancyArrow, Polygon

    sc = ls.scene
    halo = [patheffects.withStroke(linewidth=4.0, foreground="white")]
    ax.plot(*_view(sc.room[:, 0], sc.room[:, 1]), color="black", lw=2.0, zorder=3)
    where = {e.id: (e.x, e.y) for e in sc.humans + sc.objects}
    for it in sc.unique_interactions():
        (xa, ya), (xb, yb) = where[it.a], where[it.b]
        ax.plot(*_view(np.array([xa, xb]), np.array([ya, yb])), color="#d62728", lw=2.0,
                ls=(0, (4, 2)), zorder=4, path_effects=halo)
    half = OBJECT_SIDE / 2
    corners = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    for e in sc.objects:
        c, s = math.cos(e.yaw), math.sin(e.yaw)
        pts = corners @ np.array([[c, s], [-s, c]]) + np.array([e.x, e.y])
        ax.add_patch(Polygon(np.column_stack(_view(pts[:, 0], pts[:, 1])), closed=True,
                             facecolor="#c8a165", edgecolor="black", lw=1.2, zorder=5))
    for e in sc.humans:
        ax.add_patch(Circle(_view(e.x, e.y), HUMAN_RADIUS, facecolor="#f2f2f2",
                            edgecolor="black", lw=1.2, zorder=6))
        dx, dy = _view(math.cos(e.yaw), math.sin(e.yaw))
        ax.add_patch(FancyArrow(*_view(e.x, e.y), 0.45 * dx, 0.45 * dy, width=0.05,
                                head_width=0.2, head_length=0.15, length_includes_head=True,
                                color="black", zorder=7))
    # the robot at the origin of its own frame, heading +x (up the page)
    ax.add_patch(Circle((0.0, 0.0), ROBOT_RADIUS, facecolor="#d62728", edgecolor="black",
                        lw=1.2, zorder=6))
    ax.add_patch(FancyArrow(0.0, 0.0, 0.0, 0.55, width=0.06, head_width=0.24, head_length=0.18,
                            length_includes_head=True, color="black", zorder=7))


def _legend(fig: Figure) -> None:
    from matplotlib import patheffects
    from matplotlib.lines import Line2D

    halo = [patheffects.withStroke(linewidth=4.0, foreground="white")]
    handles = [
        Line2D([], [], marker="o", ls="", mfc="#d62728", mec="black", ms=9, label="robot"),
        Line2D([], [], marker="o", ls="", mfc="#f2f2f2", mec="black", ms=9, label="human"),
        Line2D([], [], marker="s", ls="", mfc="#c8a165", mec="black", ms=9, label="object"),
        Line2D([], [], color="#d62728", lw=2.0, ls=(0, (4, 2)), path_effects=halo,
               label="interaction"),
        Line2D([], [], color="black", lw=2.0, label="room"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9,
               frameon=False)


def _auto_figsize(grid: GridGeometry, longest: float = 7.0) -> tuple[float, float]:
    """Figure size [in] whose plot area has the shape of the grid (x vertical, y horizontal)."""
    span_v = grid.width * grid.resolution  # x extent, drawn vertically
    span_h = grid.height * grid.resolution
    scale = longest / max(span_v, span_h)
    return (round(max(5.5, span_h * scale + 2.4), 2), round(max(4.5, span_v * scale + 1.5), 2))


def draw_heatmap(
    scene_path: str | Path,
    output: str | Path,
    index: int = 0,
    model: Any = None,
    resolution: float = 0.05,
    yaw: float = 0.0,
    headings: int = 0,
    *,
    figsize: tuple[float, float] | None = None,
    dpi: int = 120,
) -> Path:
    """Draw scene `index` of a SocNav1 file with the model's compliance heat map; write a PNG.

    Args:
        scene_path: SocNav1 JSON-lines file.
        output: the PNG to write (parent folders are created).
        index: 0-based scene (line) of the file.
        model: checkpoint path, None (the shipped GAT) or "proxemics".
        resolution: cell size [m/cell].
        yaw: robot heading at every cell [rad] (REP 103, 0 = the robot's own forward).
        headings: if > 0, the worst compliance over this many evenly spaced headings.
        figsize, dpi: the image is figsize [in] × dpi pixels; by default the figure's
            shape follows the room's.

    Returns the path written.
    """
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon
    except ImportError as exc:
        raise ImportError(
            "drawing heat maps needs matplotlib: pip install matplotlib / the viz extra "
            "(pip install 'sngnn_ros[viz]')"
        ) from exc

    ls = read_scene_line(scene_path, index)
    grid, comp, at_robot, name = compliance_grid(ls, model, resolution, yaw, headings)

    if figsize is None:
        figsize = _auto_figsize(grid)
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_facecolor("0.82")  # outside the room: grey (the heat map is transparent there)
    cmap = matplotlib.colormaps[COLORMAP].with_extremes(bad=(0.0, 0.0, 0.0, 0.0))
    x0, y0 = grid.origin_x, grid.origin_y
    x1 = x0 + grid.width * grid.resolution
    y1 = y0 + grid.height * grid.resolution
    # rows of the displayed image run along x (vertical), columns along y (horizontal)
    shown = np.ma.masked_invalid(_pad_one_cell(comp).T)
    im = ax.imshow(shown, origin="lower", extent=(y0, y1, x0, x1), cmap=cmap,
                   vmin=0.0, vmax=1.0, interpolation="nearest", zorder=1)
    # clip to the room so the cells' staircase does not stick out of the walls
    room = Polygon(np.column_stack(_view(ls.scene.room[:, 0], ls.scene.room[:, 1])),
                   closed=True, transform=ax.transData)
    im.set_clip_path(room)
    _draw_scene(ax, ls)
    ax.set_xlim(y1, y0)  # +y (the robot's left) to the left
    ax.set_ylim(x0, x1)
    ax.set_aspect("equal")
    ax.set_xlabel("← y [m] (robot's left)")
    ax.set_ylabel("x [m] (robot's forward)")
    ax.grid(color="white", alpha=0.25, lw=0.5)
    cbar = fig.colorbar(im, ax=ax, shrink=0.85)
    cbar.set_label(COLORBAR_LABEL)
    _legend(fig)
    how = (f"worst of {headings} headings" if headings
           else f"heading {math.degrees(yaw):.0f}° at every cell")
    label = f"label {ls.score:.2f}" if math.isfinite(ls.score) else "unlabelled"
    ax.set_title(f"SocNav1 {ls.identifier or f'#{index}'}: {label}, {name} {at_robot:.2f}\n"
                 f"{Path(scene_path).name} [{index}], {how}, {grid.resolution:g} m cells",
                 fontsize=10)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
