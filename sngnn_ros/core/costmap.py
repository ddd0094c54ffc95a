"""Social costmap maths: a grid of candidate poses, compliance -> cost, the room mask.

Grid convention (that of nav_msgs/OccupancyGrid): cell (row, col) has its
lower-left corner at origin + (col, row) * resolution, so its centre is at
origin + (col + 0.5, row + 0.5) * resolution; cells are stored row-major,
index = row * width + col. The grid is axis-aligned with the scene's frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from .adaptive import AdaptiveSettings, EvaluationCancelled, adaptive_compliance
from .scene import Scene, SceneError

if TYPE_CHECKING:  # the engine (and torch) only where a map is computed
    from .engine import ComplianceEstimator, ScenePlan

UNKNOWN = -1
LETHAL = 100
FREE = 0
EVALUATIONS = ("exact", "adaptive")
Evaluation = Literal["exact", "adaptive"]

__all__ = [
    "EVALUATIONS", "AdaptiveSettings", "Costmap", "EvaluationCancelled", "GridGeometry",
    "HeadingPolicy", "compliance_to_cost", "compute_costmap",
]


@dataclass(frozen=True)
class GridGeometry:
    """An axis-aligned grid: origin [m] of the corner of cell (0, 0), resolution [m/cell]."""

    origin_x: float
    origin_y: float
    resolution: float
    width: int  # cells along x
    height: int  # cells along y

    def __post_init__(self) -> None:
        vals = (self.origin_x, self.origin_y, self.resolution)
        if not all(math.isfinite(v) for v in vals):
            raise SceneError(f"grid geometry must be finite, got {vals}")
        if self.resolution <= 0 or self.width < 1 or self.height < 1:
            raise SceneError(
                f"grid needs resolution > 0 and at least one cell, got {self.resolution} m, "
                f"{self.width}x{self.height}"
            )

    @classmethod
    def centred(cls, cx: float, cy: float, size_x: float, size_y: float,
                resolution: float) -> GridGeometry:
        """A grid of about size_x × size_y metres centred on (cx, cy)."""
        w = max(1, int(round(size_x / resolution)))
        h = max(1, int(round(size_y / resolution)))
        return cls(cx - 0.5 * w * resolution, cy - 0.5 * h * resolution, resolution, w, h)

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    def axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The cell centres [m] along x (width,) and along y (height,)."""
        return (self.origin_x + (np.arange(self.width) + 0.5) * self.resolution,
                self.origin_y + (np.arange(self.height) + 0.5) * self.resolution)

    def cell_centres(self) -> NDArray[np.float64]:
        """(height * width, 2) cell centres [m], row-major."""
        xx, yy = np.meshgrid(*self.axes())
        return np.stack([xx.ravel(), yy.ravel()], axis=1)

    def inside(self, poly: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(height * width,) which cell centres lie inside the closed polygon (M, 2).

        The even-odd rule of `scene.points_in_polygon`, cell for cell, by scanlines:
        one row of centres shares its y, so the edge crossings are found once per
        row (O(rows × edges)) and each centre counts the crossings left of it
        (O(cells × most crossings of a row): 2 for a convex room), instead of
        testing every cell against every edge.
        """
        xs, ys = self.axes()
        x0, y0, x1, y1 = poly[:-1, 0], poly[:-1, 1], poly[1:, 0], poly[1:, 1]
        py = ys[:, None]
        crosses = (y0 > py) != (y1 > py)  # (rows, edges)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = np.where(crosses, x0 + (py - y0) * (x1 - x0) / (y1 - y0), np.inf)
        n_cross = crosses.sum(axis=1)
        k = int(n_cross.max()) if len(n_cross) else 0
        xi = np.sort(xi, axis=1)[:, :k]  # each row's crossings, then inf
        # crossings right of x: n - #(crossings <= x); inside when that is odd
        left = (xi[:, :, None] <= xs[None, None, :]).sum(axis=1)
        return ((n_cross[:, None] - left) % 2 == 1).ravel()

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """(row, col) of the cell holding (x, y), or None when outside the grid."""
        col = math.floor((x - self.origin_x) / self.resolution)
        row = math.floor((y - self.origin_y) / self.resolution)
        if 0 <= col < self.width and 0 <= row < self.height:
            return row, col
        return None


Aggregate = Literal["min", "mean"]


@dataclass(frozen=True)
class HeadingPolicy:
    """Which robot heading(s) each cell is scored with.

    - ``HeadingPolicy.fixed(yaw)``: every cell at one yaw [rad] (e.g. the robot's
      current heading);
    - ``HeadingPolicy.aggregate(n, "min" | "mean")``: n headings evenly spaced over
      the full turn, combined per cell — "min" is the worst case (most cautious),
      "mean" the average.
    """

    yaws: tuple[float, ...]
    aggregate: Aggregate = "min"

    @classmethod
    def fixed(cls, yaw: float) -> HeadingPolicy:
        return cls((float(yaw),), "min")

    @classmethod
    def around(cls, n: int, how: Aggregate = "min", offset: float = 0.0) -> HeadingPolicy:
        if n < 1:
            raise ValueError("need at least one heading")
        return cls(tuple(offset + 2 * math.pi * k / n for k in range(n)), how)

    def __post_init__(self) -> None:
        if not self.yaws or not all(math.isfinite(y) for y in self.yaws):
            raise SceneError(f"headings must be finite and non-empty, got {self.yaws}")
        if self.aggregate not in ("min", "mean"):
            raise ValueError(f"aggregate must be 'min' or 'mean', got {self.aggregate!r}")


COST_SHAPES = ("power", "disturbing")
#: [0..1] SocNav1's labels: the middle of the raters' scale, and the spread of one rater's
#: label about the scene's (the pooled within-scenario variance 0.0158, shared/socnav1)
LABEL_MIDDLE, LABEL_SD = 0.5, math.sqrt(0.0158)


def _disturbing(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """The chance that a rater labels a pose of compliance `c` below the middle of the scale:
    Phi((0.5 - c) / sd), with SocNav1's spread of one rater's label (`LABEL_SD`)."""
    z = (LABEL_MIDDLE - c) / (LABEL_SD * math.sqrt(2.0))
    return 0.5 * (1.0 + _erf(z))


def _erf(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """erf (numpy has none): Abramowitz and Stegun 7.1.26, |error| < 1.5e-7."""
    t = 1.0 / (1.0 + 0.3275911 * np.abs(x))
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (
        -1.453152027 + t * 1.061405429))))
    return np.sign(x) * (1.0 - poly * np.exp(-x * x))


def cost_fraction(compliance: NDArray[np.floating], exponent: float = 1.0,
                  shape: str = "power") -> NDArray[np.float64]:
    """s ** exponent (0..1), compliance c clipped to 0..1, where s is 1 - c (``power``) or the
    chance that a SocNav1 rater calls the pose disturbing (``disturbing``: the label below
    the middle of the scale, `_disturbing`)."""
    c = np.clip(np.asarray(compliance, dtype=np.float64), 0.0, 1.0)
    s = 1.0 - c if shape == "power" else _disturbing(c)
    return s ** exponent


def compliance_to_cost(compliance: NDArray[np.floating], exponent: float = 1.0,
                       shape: str = "power") -> NDArray[np.int8]:
    """Cost 0..100 = round(100 * `cost_fraction`)."""
    return np.rint(100.0 * cost_fraction(compliance, exponent, shape)).astype(np.int8)


@dataclass(frozen=True)
class Costmap:
    """A social costmap: compliance (NaN outside the room) and cost (-1 unknown).

    With the exact evaluation every cell inside the room is scored by the
    network. With the adaptive one (`sngnn_ros.core.adaptive`) the cells in
    `scored` hold the network's own score and the other inside cells hold
    compliance interpolated bilinearly from scored ones; `cost` is made from
    `compliance` the same way in both cases.
    """

    grid: GridGeometry
    compliance: NDArray[np.float32]  # (height, width) 0..1, NaN outside the room
    cost: NDArray[np.int8]  # (height, width), 0..100, `outside` value outside the room
    inside: NDArray[np.bool_]  # (height, width) cell centre inside the room polygon
    scored: NDArray[np.bool_] | None = None  # (height, width) cells scored by the network;
    # None = all inside cells (the exact evaluation)
    n_poses: int | None = None  # poses the network scored for this map (cells × headings)

    @classmethod
    def uniform(cls, grid: GridGeometry, cost: int = FREE) -> Costmap:
        """A map of `grid` with every cell at `cost` (-1..100) and nothing evaluated.

        What the node publishes before it can compute a map, and instead of a stale
        one (Nav2 waits for a first map and never expires a latched one): the
        default 0 says "no social cost" everywhere.
        """
        if not -1 <= cost <= 100:
            raise ValueError(f"cost must be in -1..100, got {cost}")
        shape = (grid.height, grid.width)
        return cls(grid, np.full(shape, np.nan, np.float32), np.full(shape, cost, np.int8),
                   np.zeros(shape, np.bool_))

    def shaped(self, exponent: float, shape: str = "power") -> Costmap:
        """This map with the cost of every evaluated cell made from its compliance by
        `compliance_to_cost` (exponent 1, shape ``power``: the map as computed). An exponent
        above 1 keeps the costs beside people and lowers the low ones far from them."""
        if not (math.isfinite(exponent) and exponent > 0):
            raise ValueError(f"exponent must be finite and > 0, got {exponent}")
        if shape not in COST_SHAPES:
            raise ValueError(f"shape must be one of {COST_SHAPES}, got {shape!r}")
        if (exponent == 1.0 and shape == "power") or not self.inside.any():
            return self
        cost = self.cost.copy()
        cost[self.inside] = compliance_to_cost(self.compliance[self.inside], exponent, shape)
        return replace(self, cost=cost)

    def capped(self, max_cost: int) -> Costmap:
        """This map with the social cost of every evaluated cell limited to `max_cost` (0..100).

        Cells outside the room keep their ``outside_room_cost``. Nav2's StaticLayer
        reads 100 as lethal and v < 100 as v * 254 / 100, so ``max_cost=99`` (251)
        never makes a person's surroundings an obstacle.
        """
        if not 0 <= max_cost <= 100:
            raise ValueError(f"max_cost must be in 0..100, got {max_cost}")
        cost = self.cost.copy()
        cost[self.inside] = np.minimum(cost[self.inside], max_cost)
        return Costmap(self.grid, self.compliance, cost, self.inside)


def compute_costmap(
    estimator: ComplianceEstimator,
    scene: Scene,
    grid: GridGeometry,
    headings: HeadingPolicy,
    outside: int = UNKNOWN,
    plan: ScenePlan | None = None,
    evaluation: Evaluation = "exact",
    adaptive: AdaptiveSettings | None = None,
    should_stop: Callable[[], bool] | None = None,
    outline: NDArray[np.float64] | None = None,
) -> Costmap:
    """Evaluate the GAT at the cell centres of `grid` that lie inside the room.

    Args:
        outside: cost given to cells outside the room polygon: -1 (unknown,
            default), 0 (free), 100 (lethal) or any value in -1..100.
        plan: a plan of `scene` made earlier by `estimator.plan` (saves re-planning).
        evaluation: "exact" scores every inside cell (the reference);
            "adaptive" scores a quadtree of cells refined where the map varies
            and interpolates the rest (`sngnn_ros.core.adaptive`; its error against
            the exact map is measured by `sngnn accuracy`).
        adaptive: the adaptive evaluation's settings (default `AdaptiveSettings()`).
        should_stop: adaptive only: polled between refinement passes; when it
            returns True, `EvaluationCancelled` is raised (drop an obsolete map).
        outline: the polygon whose cells the map covers, when it is not the scene's
            room: a room traced on a map is given to the network as it learned rooms
            (few corners, `sngnn_ros.core.room.room_as_learned`) but covers the cells
            the trace outlines (default: ``scene.room``).
    """
    if not -1 <= outside <= 100:
        raise ValueError(f"outside cost must be in -1..100, got {outside}")
    if evaluation not in EVALUATIONS:
        raise ValueError(f"evaluation must be one of {EVALUATIONS}, got {evaluation!r}")
    plan = plan if plan is not None else estimator.plan(scene)
    inside = grid.inside(scene.room if outline is None else outline)
    shape = (grid.height, grid.width)
    scored = None
    if evaluation == "adaptive":
        res = adaptive_compliance(estimator, plan, scene, (grid.origin_x, grid.origin_y),
                                  grid.resolution, inside.reshape(shape), headings.yaws,
                                  headings.aggregate, adaptive, should_stop)
        comp = res.compliance.ravel()
        scored, n_poses = res.scored, res.n_poses
    else:
        pts = grid.cell_centres()[inside]
        comp = np.full(grid.n_cells, np.nan, dtype=np.float32)
        if len(pts):
            per_heading = []
            for yaw in headings.yaws:
                poses = np.column_stack([pts, np.full(len(pts), yaw)])
                per_heading.append(estimator.score_plan(plan, poses))
            stack = np.stack(per_heading)
            comp[inside] = stack.min(0) if headings.aggregate == "min" else stack.mean(0)
        n_poses = len(pts) * len(headings.yaws)
    cost = np.full(grid.n_cells, outside, dtype=np.int8)
    cost[inside] = compliance_to_cost(comp[inside])
    return Costmap(grid, comp.reshape(shape), cost.reshape(shape), inside.reshape(shape),
                   scored, n_poses)
