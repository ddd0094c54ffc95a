"""Nav2-safe output pieces: the cost cap, the uniform map, a grid from a map's info."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Point, Pose, Quaternion
from nav_msgs.msg import MapMetaData
from sngnn_ros.msg_adapters import AdapterError, costmap_to_occupancy_grid
from sngnn_ros.msg_adapters.occupancy_grid import grid_of_map_info, occupancy_grid_to_cost

from sngnn_ros.core.costmap import Costmap, GridGeometry

GRID = GridGeometry(-1.0, 2.0, 0.5, 4, 3)


def _map() -> Costmap:
    cost = np.array([[100, 99, 50, -1], [0, 100, 100, 100], [7, 8, 9, 100]], np.int8)
    inside = cost >= 0
    inside[1, 3] = False  # outside_room_cost 100 there
    return Costmap(GRID, np.zeros(cost.shape, np.float32), cost, inside)


def test_capped_limits_social_costs_only() -> None:
    capped = _map().capped(99)
    assert capped.cost.tolist() == [[99, 99, 50, -1], [0, 99, 99, 100], [7, 8, 9, 99]]
    assert _map().capped(100).cost.tolist() == _map().cost.tolist()
    assert _map().capped(0).cost[_map().inside].max() == 0
    with pytest.raises(ValueError):
        _map().capped(101)


def test_nav2_reads_the_capped_map_as_not_lethal() -> None:
    """StaticLayer::interpretValue with lethal_threshold 100: v >= 100 lethal, else v*254/100."""
    msg = costmap_to_occupancy_grid(_map().capped(99), "map", 1)
    _, data = occupancy_grid_to_cost(msg)
    social = data[_map().inside].astype(np.int64)
    nav2 = np.where(social >= 100, 254, (social / 100.0 * 254).astype(np.int64))
    assert nav2.max() == 251 and nav2.max() < 253  # below INSCRIBED_INFLATED_OBSTACLE


def test_uniform_map() -> None:
    m = Costmap.uniform(GRID)
    assert m.cost.shape == (3, 4) and (m.cost == 0).all() and not m.inside.any()
    msg = costmap_to_occupancy_grid(m, "map", 5)
    assert msg.info.width == 4 and msg.info.height == 3 and set(msg.data) == {0}
    assert (Costmap.uniform(GRID, -1).cost == -1).all()
    with pytest.raises(ValueError):
        Costmap.uniform(GRID, 101)


def _info(**kw) -> MapMetaData:
    info = MapMetaData(resolution=0.05, width=400, height=300,
                       origin=Pose(position=Point(x=-10.0, y=-7.5, z=0.0),
                                   orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
    for k, v in kw.items():
        setattr(info, k, v)
    return info


def test_grid_of_map_info() -> None:
    g = grid_of_map_info(_info())
    assert (g.origin_x, g.origin_y, g.width, g.height) == (-10.0, -7.5, 400, 300)
    assert g.resolution == pytest.approx(0.05)
    with pytest.raises(AdapterError, match="rotated"):
        grid_of_map_info(_info(origin=Pose(orientation=Quaternion(x=0.0, y=0.0, z=1.0, w=0.0))))
    with pytest.raises(AdapterError, match="map info"):
        grid_of_map_info(_info(width=0))
