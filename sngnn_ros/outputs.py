"""What the published map holds besides the model's costs: the cost cap and placeholder maps.

Nav2's StaticLayer reads an OccupancyGrid value v < 100 as cost v * 254 / 100
and 100 as LETHAL; a lethal cell under the robot is inflated and can leave
it "in collision", unable to move. So social costs are capped at
``max_cost`` (default 99: the highest non-lethal value) unless a user asks
for lethal ones; cells outside the room keep ``outside_room_cost`` as given.

A latched map never expires in Nav2, and Nav2 cannot plan until every layer
has received a map. So the node publishes a *placeholder*: the grid filled
with -1 (unknown; read as free by a costmap with ``track_unknown_space:
false``, which docs/nav2.md requires) promptly after activation while inputs
are still missing, and again in place of the last map when the inputs go
stale (a tracker that died must not leave old costs behind).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .costmap import UNKNOWN, Costmap, GridGeometry

__all__ = ["cap_costs", "placeholder"]


def cap_costs(costmap: Costmap, max_cost: int) -> Costmap:
    """The costmap with every cost inside the room capped at `max_cost` (0..100)."""
    if not 0 <= max_cost <= 100:
        raise ValueError(f"max_cost must be in 0..100, got {max_cost}")
    if max_cost >= 100:
        return costmap
    cost = costmap.cost.copy()
    inside = costmap.inside & (cost > max_cost)
    cost[inside] = max_cost
    return replace(costmap, cost=cost)


def placeholder(grid: GridGeometry) -> Costmap:
    """A map of `grid` that says nothing: every cell -1 (unknown), no compliance."""
    shape = (grid.height, grid.width)
    return Costmap(grid, np.full(shape, np.nan, dtype=np.float32),
                   np.full(shape, UNKNOWN, dtype=np.int8), np.zeros(shape, dtype=bool))
