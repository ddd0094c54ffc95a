"""`sngnn_ros.outputs`: the cost cap and the placeholder map."""

from __future__ import annotations

import numpy as np
import pytest

from sngnn_ros.costmap import Costmap, GridGeometry
from sngnn_ros.outputs import cap_costs, placeholder

GRID = GridGeometry(0.0, 0.0, 0.5, 3, 2)


def test_the_cap_applies_inside_the_room_only() -> None:
    cost = np.array([[100, 99, 40], [100, -1, 100]], dtype=np.int8)
    inside = np.array([[True, True, True], [False, False, True]])
    cm = Costmap(GRID, np.zeros((2, 3), np.float32), cost, inside)
    out = cap_costs(cm, 80)
    np.testing.assert_array_equal(out.cost, [[80, 80, 40], [100, -1, 80]])
    assert cap_costs(cm, 100) is cm
    np.testing.assert_array_equal(cm.cost[0], [100, 99, 40])  # the input is not changed
    with pytest.raises(ValueError):
        cap_costs(cm, 101)


def test_a_placeholder_is_unknown_everywhere() -> None:
    p = placeholder(GRID)
    assert p.grid == GRID and p.cost.shape == (2, 3) and (p.cost == -1).all()
    assert not p.inside.any() and np.isnan(p.compliance).all()
