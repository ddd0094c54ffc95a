"""The planner of `sngnn navigate`: Nav2's reading of the social map, a shortest path on it.

- **What Nav2 makes of each cell.** The costmap is read as Nav2's StaticLayer
  reads an OccupancyGrid with ``trinary_costmap: false`` (StaticLayer::interpretValue,
  ``lethal_cost_threshold`` 100, ``track_unknown_space`` false): a value v of
  0..99 becomes ``int(v / 100 * 254)`` (99 -> 251), 100 becomes LETHAL (254) and
  unknown (-1) FREE (0). `nav2_cost`.
- **The cost of a cell** is ``neutral + factor * c / 252`` for a Nav2 cost c of
  0..252 (Smac Planner 2D's travel cost: 1 + ``cost_travel_multiplier`` · c / 252),
  and impassable where c >= 253 or where the cell's centre is within
  `lethal_radius` of a person (the robot's radius plus a person's: the bodies).
- **The plan** is the cheapest 8-connected path on that grid (a step costs its
  length times the mean cost of its two cells), from the robot's cell to the
  goal's: found by scikit-image's `MCP_Geometric` (Dijkstra; the default, what
  every record was made with) or by an A* search (``search="astar"``: `astar`, as
  Nav2's Smac Planner 2D searches; far faster). Both find the least cost; where
  several paths cost that (open floor), Dijkstra's choice is left to rounding and
  A*'s runs along the straight line, so the robot's runs, and the figures, differ
  somewhat (docs/speed.md, "The planner's search").

The planning grid is the episode's room at the social map's resolution; the
social map (8 m × 8 m around the robot) is written into it where it covers it,
the rest of the room free, as in a global costmap whose social layer covers
the window the node publishes.

The Dijkstra search needs scikit-image (the ``bench`` extra), imported only when such
a plan is made; the A* search is a C extension of this package (or the same in Python).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...core.costmap import GridGeometry
from .astar import least_cost_path

__all__ = ["LETHAL", "MAX_NON_OBSTACLE", "NEEDS_SKIMAGE", "SEARCHES", "PlannerSettings",
           "cell_costs", "nav2_cost", "nearest_passable", "plan_path", "social_layer"]

LETHAL = 254  # nav2_costmap_2d::LETHAL_OBSTACLE
MAX_NON_OBSTACLE = 252  # nav2_costmap_2d::MAX_NON_OBSTACLE
SEARCHES = ("dijkstra", "astar")  # PlannerSettings.search: plan_path's two searches
NEEDS_SKIMAGE = ("the planner's Dijkstra search needs scikit-image: pip install "
                 "'sngnn_ros[bench]' (or scikit-image), or tools/bootstrap for the "
                 "development environment (--search astar does without)")


@dataclass(frozen=True)
class PlannerSettings:
    """How the planner weighs the social cost (module docstring)."""

    factor: float = 3.0  # the social cost's weight: Smac 2D's cost_travel_multiplier
    neutral: float = 1.0  # cost of a free cell (per metre travelled)
    lethal_radius: float = 0.45  # [m] robot radius 0.25 + person radius 0.2
    search: str = "dijkstra"  # plan_path's search: "dijkstra" (scikit-image's MCP) or "astar"

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"search must be one of {SEARCHES}, not {self.search!r}")


def nav2_cost(occupancy: NDArray[np.integer]) -> NDArray[np.uint8]:
    """Nav2's cost 0..254 of OccupancyGrid values -1..100 (StaticLayer, trinary false)."""
    v = np.asarray(occupancy, dtype=np.int64)
    out = (np.clip(v, 0, 100) * LETHAL // 100).astype(np.uint8)  # int(v / 100 * 254)
    out[v >= 100] = LETHAL
    out[v < 0] = 0  # unknown, not tracked: FREE_SPACE
    return out


def social_layer(plan: GridGeometry, window: GridGeometry | None,
                 occupancy: NDArray[np.integer] | None) -> NDArray[np.uint8]:
    """(height, width) Nav2 costs of the planning grid: the social map's where it covers the
    grid (both grids' cells must line up: the same resolution, corners a whole number of cells
    apart), 0 elsewhere or without a map."""
    out = np.zeros((plan.height, plan.width), np.uint8)
    if window is None or occupancy is None:
        return out
    if not math.isclose(window.resolution, plan.resolution, rel_tol=1e-6):
        raise ValueError("the social map and the planning grid need the same resolution")
    dc = int(round((window.origin_x - plan.origin_x) / plan.resolution))
    dr = int(round((window.origin_y - plan.origin_y) / plan.resolution))
    r0, c0 = max(dr, 0), max(dc, 0)
    r1, c1 = min(dr + window.height, plan.height), min(dc + window.width, plan.width)
    if r1 > r0 and c1 > c0:
        out[r0:r1, c0:c1] = nav2_cost(occupancy[r0 - dr:r1 - dr, c0 - dc:c1 - dc])
    return out


def cell_costs(plan: GridGeometry, social: NDArray[np.uint8], people: NDArray[np.float64],
               settings: PlannerSettings, blocked: NDArray[np.bool_] | None = None
               ) -> NDArray[np.float64]:
    """(height, width) cost of each cell: neutral + factor · c / 252; inf where lethal (a Nav2
    cost of 253 or more, within `lethal_radius` of a person at (M, 2+) [m], or `blocked`:
    walls and objects)."""
    costs = settings.neutral + settings.factor * np.minimum(social, MAX_NON_OBSTACLE) \
        / MAX_NON_OBSTACLE
    costs[social > MAX_NON_OBSTACLE] = np.inf
    if blocked is not None:
        costs[blocked] = np.inf
    res, r = plan.resolution, settings.lethal_radius
    reach = int(math.ceil(r / res)) + 1
    for x, y in np.asarray(people, np.float64)[:, :2]:
        col, row = int((x - plan.origin_x) / res), int((y - plan.origin_y) / res)
        r0, r1 = max(row - reach, 0), min(row + reach + 1, plan.height)
        c0, c1 = max(col - reach, 0), min(col + reach + 1, plan.width)
        if r1 <= r0 or c1 <= c0:
            continue
        cy = plan.origin_y + (np.arange(r0, r1) + 0.5) * res
        cx = plan.origin_x + (np.arange(c0, c1) + 0.5) * res
        near = (cx[None, :] - x) ** 2 + (cy[:, None] - y) ** 2 <= r * r
        costs[r0:r1, c0:c1][near] = np.inf
    return costs


def plan_path(plan: GridGeometry, costs: NDArray[np.float64], start: tuple[float, float],
              goal: tuple[float, float], search: str = "dijkstra"
              ) -> NDArray[np.float64] | None:
    """The cheapest path (L, 2) [m] of cell centres from `start`'s cell to `goal`'s, found by
    `search` (`SEARCHES`); None when either is outside the grid or impassable, or no path
    joins them."""
    a, b = plan.cell_of(*start), plan.cell_of(*goal)
    if a is None or b is None or not (np.isfinite(costs[a]) and np.isfinite(costs[b])):
        return None
    if search == "astar":
        found = least_cost_path(costs, a, b)
        if found is None:
            return None
        cells = found[0].astype(np.float64)
    elif search == "dijkstra":
        from skimage.graph import MCP_Geometric

        mcp = MCP_Geometric(costs, fully_connected=True)
        total, _ = mcp.find_costs([a], [b])
        if not np.isfinite(total[b]):
            return None
        cells = np.asarray(mcp.traceback(b), dtype=np.float64)  # (L, 2) row, col
    else:
        raise ValueError(f"search must be one of {SEARCHES}, not {search!r}")
    return np.column_stack([plan.origin_x + (cells[:, 1] + 0.5) * plan.resolution,
                            plan.origin_y + (cells[:, 0] + 0.5) * plan.resolution])


def nearest_passable(plan: GridGeometry, costs: NDArray[np.float64], xy: tuple[float, float],
                     within_m: float) -> tuple[float, float] | None:
    """`xy` when its cell is passable, else the centre of the nearest passable cell within
    `within_m` [m] (a robot whose controller cut a corner into a body's or a wall's
    inflation plans from where it can leave it, as Nav2 clears the robot's footprint); None
    when there is none."""
    cell = plan.cell_of(*xy)
    if cell is None:
        return None
    if np.isfinite(costs[cell]):
        return xy
    n = int(math.ceil(within_m / plan.resolution))
    r0, c0 = max(cell[0] - n, 0), max(cell[1] - n, 0)
    box = costs[r0:cell[0] + n + 1, c0:cell[1] + n + 1]
    rr, cc = np.nonzero(np.isfinite(box))
    if not len(rr):
        return None
    cx = plan.origin_x + (cc + c0 + 0.5) * plan.resolution
    cy = plan.origin_y + (rr + r0 + 0.5) * plan.resolution
    d = np.hypot(cx - xy[0], cy - xy[1])
    k = int(np.argmin(d))
    return (float(cx[k]), float(cy[k])) if d[k] <= within_m else None
