"""The planner's least-cost search: A* on the grid of cell costs.

The path is the cheapest 8-connected one, a step costing its length (1, or √2 on a
diagonal, in cells) times the mean cost of its two cells, as with scikit-image's
`MCP_Geometric` (a Dijkstra search: `planner.plan_path`'s ``search="dijkstra"``). A* reaches
the same least cost while taking far fewer cells off its queue: its heuristic, the
cheapest cell's cost times the octile distance to the goal, never overestimates what is
left (Nav2's Smac Planner 2D searches the same way).

Where several paths cost the least (open floor: every staircase of the same diagonal and
straight steps), the search takes the one along the straight line from start to goal:

- the queue compares estimates in whole quanta of `QUANTUM` (costs that differ only by
  rounding tie), and among equal ones takes the cell nearest the straight line first, then
  the one nearest the goal, so it runs along the line instead of widening over every
  equally cheap way (the cost found is at most one quantum above the least);
- a cell reached as cheaply (within `TIE`) from a cell nearer the line takes that one as
  its parent.

Dijkstra's choice among such paths is left to rounding: mostly one straight and one
diagonal leg, up to metres off the line (docs/speed.md, "The planner's search").

Every choice is fixed by a total order (the queue's least (quantised f, distance off the
line, h, cell); neighbours row by row, left to right), so the C search
(`sngnn_ros._grid_astar`, csrc/grid_astar.c) and the Python one here, used where the
extension was not built, return the same path cell for cell (a test holds them to it).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

try:  # the optional C extension (setup.py): without it, the same search in Python
    from ..._grid_astar import search as _c_search
except ImportError:  # pragma: no cover - depends on the build
    _c_search = None

__all__ = ["HAVE_C", "least_cost_path"]

HAVE_C = _c_search is not None
_SQRT2 = math.sqrt(2.0)
QUANTUM = 1e-6  # the queue compares estimates in whole quanta (csrc/grid_astar.c, key)
TIE = 1e-9  # ways to a cell within this of each other in cost are as cheap (grid_astar.c)
_STEPS = [(dr, dc, _SQRT2 if dr and dc else 1.0)
          for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def least_cost_path(costs: NDArray[np.float64], start: tuple[int, int], goal: tuple[int, int],
                    use_c: bool | None = None) -> tuple[NDArray[np.int64], float, int] | None:
    """The cheapest path from cell `start` to `goal` ((row, col) of `costs` (H, W); a cell
    whose cost is not finite, or negative, is impassable): its cells (L, 2) row, col from
    start to goal, its cost and how many cells the search took off its queue; None when
    either end is impassable or no path joins them. `use_c` None: the C search where it was
    built; False: the Python one."""
    grid = np.ascontiguousarray(costs, dtype=np.float64)
    if grid.ndim != 2 or grid.size == 0:
        raise ValueError(f"least_cost_path: costs must be a non-empty 2-D grid, not {grid.shape}")
    height, width = grid.shape
    for r, c in (start, goal):
        if not (0 <= r < height and 0 <= c < width):
            raise ValueError(f"least_cost_path: cell {(r, c)} is outside the {height}x{width} grid")
    floor = float(grid.min(where=np.isfinite(grid) & (grid >= 0), initial=math.inf))
    floor = floor if math.isfinite(floor) else 0.0  # nothing passable
    s, g = start[0] * width + start[1], goal[0] * width + goal[1]
    if use_c is None:
        use_c = HAVE_C
    if use_c and _c_search is None:
        raise RuntimeError("least_cost_path: the C search (sngnn_ros._grid_astar) is not built")
    found = (_c_search(grid, height, width, s, g, floor) if use_c
             else _search(grid, height, width, s, g, floor))
    if found is None:
        return None
    cells, total, expanded = found
    flat = np.asarray(cells, dtype=np.int64)
    return np.column_stack([flat // width, flat % width]), float(total), int(expanded)


def _octile(r: int, c: int, gr: int, gc: int) -> float:
    dr, dc = abs(r - gr), abs(c - gc)
    hi, lo = max(dr, dc), min(dr, dc)
    return float(hi - lo) + _SQRT2 * float(lo)


def _key(f: float) -> int:
    return math.floor(f / QUANTUM + 0.5)


def _search(grid: NDArray[np.float64], height: int, width: int, start: int, goal: int,
            floor: float) -> tuple[list[int], float, int] | None:
    """csrc/grid_astar.c's search, step for step, in Python."""
    cost = grid.ravel().tolist()
    passable = [math.isfinite(v) and v >= 0.0 for v in cost]
    if not (passable[start] and passable[goal]):
        return None
    gr, gc = divmod(goal, width)
    sr, sc = divmod(start, width)

    def off(r: int, c: int) -> int:  # how far off the straight line start-goal (x2 area)
        return abs((gr - sr) * (c - sc) - (gc - sc) * (r - sr))

    g = [math.inf] * (height * width)
    parent = [-1] * (height * width)
    done = [False] * (height * width)
    g[start] = 0.0
    h0 = floor * _octile(*divmod(start, width), gr, gc)
    queue = [(_key(h0), 0, h0, start)]
    expanded = 0
    while queue:
        *_, u = heapq.heappop(queue)
        if done[u]:
            continue
        done[u] = True
        expanded += 1
        if u == goal:
            break
        ur, uc = divmod(u, width)
        for dr, dc, step in _STEPS:
            r, c = ur + dr, uc + dc
            if not (0 <= r < height and 0 <= c < width):
                continue
            v = r * width + c
            if done[v] or not passable[v]:
                continue
            gv = g[u] + step * ((cost[u] + cost[v]) * 0.5)
            if gv < g[v] - TIE:
                g[v], parent[v] = gv, u
                h = floor * _octile(r, c, gr, gc)
                heapq.heappush(queue, (_key(gv + h), off(r, c), h, v))
            elif gv <= g[v] + TIE and off(ur, uc) < off(*divmod(parent[v], width)):
                parent[v] = u  # as cheap: the way nearer the straight line
    if not done[goal]:
        return None
    cells = [goal]
    while cells[-1] != start:
        cells.append(parent[cells[-1]])
    return cells[::-1], g[goal], expanded
