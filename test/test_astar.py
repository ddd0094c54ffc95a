"""The benchmark planner's A* search (sngnn_ros.offline.navigate.astar, csrc/grid_astar.c):
the least cost, as scikit-image's Dijkstra finds it; C and Python alike, cell for cell."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sngnn_ros.core.costmap import GridGeometry
from sngnn_ros.offline.navigate.astar import HAVE_C, least_cost_path
from sngnn_ros.offline.navigate.planner import PlannerSettings, plan_path

skimage_graph = pytest.importorskip("skimage.graph")


def _grids(n: int, seed: int = 0):
    """Random cost grids: open floor, social costs, impassable cells; random ends."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        costs = 1.0 + rng.choice([0.0, 0.0, 1.0, 3.0], (h, w)) * rng.random((h, w))
        if k % 3 == 0:
            costs = np.ones((h, w))  # open floor: many paths of the least cost
        costs[rng.random((h, w)) < 0.25] = np.inf
        start = (int(rng.integers(h)), int(rng.integers(w)))
        goal = (int(rng.integers(h)), int(rng.integers(w)))
        yield costs, start, goal


def _dijkstra_cost(costs, start, goal) -> float:
    if not (np.isfinite(costs[start]) and np.isfinite(costs[goal])):
        return math.inf
    mcp = skimage_graph.MCP_Geometric(costs, fully_connected=True)
    total, _ = mcp.find_costs([start], [goal])
    return float(total[goal])


def _path_cost(costs, cells) -> float:
    steps = np.abs(np.diff(cells, axis=0))
    length = np.where(steps.sum(axis=1) == 2, math.sqrt(2.0), 1.0)
    c = costs[cells[:, 0], cells[:, 1]]
    return float(np.sum(length * (c[1:] + c[:-1]) * 0.5))


def test_least_cost_is_dijkstras_and_the_path_is_a_path():
    found_some = False
    for costs, start, goal in _grids(150):
        found = least_cost_path(costs, start, goal)
        best = _dijkstra_cost(costs, start, goal)
        if found is None:
            assert not math.isfinite(best)
            continue
        found_some = True
        cells, total, expanded = found
        assert total == pytest.approx(best, rel=0, abs=1e-5)
        assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
        assert np.abs(np.diff(cells, axis=0)).max(initial=0) <= 1  # 8-connected steps
        assert np.all(np.isfinite(costs[cells[:, 0], cells[:, 1]]))
        assert _path_cost(costs, cells) == pytest.approx(total, rel=0, abs=1e-6)
        assert 1 <= expanded <= costs.size
    assert found_some


@pytest.mark.skipif(not HAVE_C, reason="the C search (sngnn_ros._grid_astar) is not built here")
def test_c_and_python_find_the_same_path_cell_for_cell():
    yy, xx = np.mgrid[:120, :150]
    field = np.ones((120, 150))  # a planner's grid: open floor, people's costs, bodies
    for y, x in ((30, 40), (60, 75), (90, 100), (40, 120)):
        d = np.hypot(yy - y, xx - x)
        field += 3.0 * np.exp(-(d / 15.0) ** 2)
        field[d < 8] = np.inf
    cases = [(field, (2, 3), (117, 146)), (field, (115, 5), (4, 140))]
    for costs, start, goal in cases + list(_grids(150, seed=1)):
        c = least_cost_path(costs, start, goal, use_c=True)
        py = least_cost_path(costs, start, goal, use_c=False)
        if c is None or py is None:
            assert c is None and py is None
            continue
        assert np.array_equal(c[0], py[0])
        assert c[1] == py[1] and c[2] == py[2]


def test_on_open_floor_it_runs_along_the_straight_line_and_looks_at_little_else():
    """Across an open 200 x 200 floor every staircase of 145 diagonal and 40 straight steps
    costs the least; the search takes the one along the straight line (as a robot would
    drive), not one straight and one diagonal leg up to 2 m off it, and looks at about the
    path's cells only, where Dijkstra looks at most of the floor."""
    costs = np.ones((200, 200))
    start, goal = np.array([5, 5]), np.array([190, 150])
    cells, total, expanded = least_cost_path(costs, tuple(start), tuple(goal))
    assert total == pytest.approx(145 * math.sqrt(2.0) + 40)
    d = goal - start
    off = np.abs(d[0] * (cells[:, 1] - start[1]) - d[1] * (cells[:, 0] - start[0]))
    assert off.max() / np.hypot(*d) < 1.0  # within a cell of the line
    assert expanded <= 2 * len(cells)


def test_no_path_and_bad_input():
    costs = np.ones((5, 5))
    costs[:, 2] = np.inf  # a wall from top to bottom
    assert least_cost_path(costs, (0, 0), (4, 4)) is None
    assert least_cost_path(costs, (0, 2), (4, 4)) is None  # starts in the wall
    costs[2, 2] = np.nan  # not a number: impassable too
    assert least_cost_path(costs, (0, 0), (4, 4)) is None
    cells, total, _ = least_cost_path(np.ones((3, 3)), (1, 1), (1, 1))
    assert cells.tolist() == [[1, 1]] and total == 0.0
    with pytest.raises(ValueError, match="outside"):
        least_cost_path(np.ones((3, 3)), (0, 0), (3, 0))
    with pytest.raises(ValueError, match="2-D"):
        least_cost_path(np.ones(4), (0, 0), (0, 3))


def test_plan_path_searches_agree_on_the_cost():
    """The planner's two searches (PlannerSettings.search) give paths of the same cost; the
    default is the Dijkstra search every record was made with."""
    grid = GridGeometry(-2.0, -1.0, 0.1, 40, 30)
    rng = np.random.default_rng(3)
    costs = 1.0 + 3.0 * rng.random((30, 40))
    costs[10:20, 15:18] = np.inf
    paths = {s: plan_path(grid, costs, (-1.8, 0.0), (1.7, 1.5), search=s)
             for s in ("astar", "dijkstra")}
    cost = {}
    for s, xy in paths.items():
        cells = np.column_stack([np.floor((xy[:, 1] - grid.origin_y) / grid.resolution),
                                 np.floor((xy[:, 0] - grid.origin_x) / grid.resolution)])
        cost[s] = _path_cost(costs, cells.astype(int))
    assert cost["astar"] == pytest.approx(cost["dijkstra"], rel=0, abs=1e-5)
    assert PlannerSettings().search == "dijkstra"
    with pytest.raises(ValueError, match="search"):
        PlannerSettings(search="bfs")
