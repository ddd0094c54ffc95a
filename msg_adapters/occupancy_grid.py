"""`sngnn_ros.core.costmap.Costmap` <-> nav_msgs/OccupancyGrid: the one place the layout is decided.

Layout (nav_msgs/OccupancyGrid, as map_server and Nav2 read it):
row-major ``data[row * width + col]``, row 0 at the lowest y; ``info.origin``
is the pose of the corner of cell (0, 0) (identity orientation: the grid is
axis-aligned with the frame), so the centre of cell (row, col) is at
origin + ((col + 0.5), (row + 0.5)) * resolution; values 0..100 and -1 unknown.
A map_msgs/OccupancyGridUpdate has the same layout for a ``width x height``
patch whose cell (0, 0) is cell (``x`` column, ``y`` row) of the map.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sngnn_ros.core.costmap import Costmap, GridGeometry
from sngnn_ros.core.map_room import OccupancyMap
from sngnn_ros.estimator.frames import normalize_frame
from sngnn_ros.estimator.map_patch import MapUpdate

from .classes import MessageClasses, ros_class
from .common import AdapterError, header_of, make_header, ns_to_stamp
from .geometry import planar_pose

__all__ = ["costmap_to_occupancy_grid", "grid_of_map_info", "occupancy_grid_to_cost",
           "occupancy_grid_to_map", "occupancy_grid_update_to_update"]


def costmap_to_occupancy_grid(costmap: Costmap, frame_id: str, stamp_ns: int,
                              classes: MessageClasses = ros_class) -> Any:
    """The OccupancyGrid of a costmap (cost 0..100, -1 unknown), in `frame_id` at `stamp_ns`."""
    g = costmap.grid
    cost = np.ascontiguousarray(costmap.cost, dtype=np.int8)
    if cost.shape != (g.height, g.width):
        raise AdapterError(f"cost has shape {cost.shape}, grid is {g.height}x{g.width}")
    if cost.size and (cost.min() < -1 or cost.max() > 100):
        raise AdapterError("cost values must be -1..100")
    info = classes("nav_msgs/msg/MapMetaData")(
        map_load_time=ns_to_stamp(stamp_ns, classes),
        resolution=float(g.resolution),
        width=int(g.width),
        height=int(g.height),
        origin=planar_pose(g.origin_x, g.origin_y, 0.0, classes),  # identity orientation
    )
    return classes("nav_msgs/msg/OccupancyGrid")(
        header=make_header(frame_id, stamp_ns, classes), info=info,
        data=array.array("b", cost.tobytes()))  # row-major: index = row * width + col


def occupancy_grid_to_cost(msg: Any) -> tuple[GridGeometry, NDArray[np.int8]]:
    """Inverse of `costmap_to_occupancy_grid`: the geometry and the (height, width) costs.

    Raises:
        AdapterError: a rotated origin, or data whose length is not width * height.
    """
    grid, cells = _grid_and_cells(msg)
    return grid, cells.copy()


def occupancy_grid_to_map(msg: Any) -> OccupancyMap:
    """A building map (map_server's ``map``) for `sngnn_ros.core.map_room`; its cells are a
    read-only view of the message's data (no copy of a large map).

    Raises:
        AdapterError: as `occupancy_grid_to_cost` (an empty map included).
    """
    grid, cells = _grid_and_cells(msg)
    cells.setflags(write=False)
    return OccupancyMap(grid, cells)


def _grid_and_cells(msg: Any) -> tuple[GridGeometry, NDArray[np.int8]]:
    """The geometry and a (height, width) view of the data, checked against each other."""
    grid = grid_of_map_info(msg.info)
    w, h = grid.width, grid.height
    data = np.frombuffer(msg.data, dtype=np.int8) if len(msg.data) else np.zeros(0, np.int8)
    if data.size != w * h:
        raise AdapterError(f"grid data has {data.size} cells, width*height is {w * h}")
    return grid, data.reshape(h, w)


def grid_of_map_info(info: Any) -> GridGeometry:
    """The grid an OccupancyGrid's ``info`` describes (origin, resolution, size).

    For ``grid_mode: map``: a social map with exactly the static map's geometry
    never resizes a non-rolling Nav2 costmap.

    Raises:
        AdapterError: a rotated origin (only axis-aligned grids), no cells, or a
            non-finite / non-positive resolution.
    """
    q = info.origin.orientation
    if (q.x, q.y, q.z) != (0.0, 0.0, 0.0) or q.w != 1.0:
        raise AdapterError(f"grid origin is rotated {(q.x, q.y, q.z, q.w)}: only axis-aligned "
                           "grids are supported")
    try:
        return GridGeometry(float(info.origin.position.x), float(info.origin.position.y),
                            float(info.resolution), int(info.width), int(info.height))
    except ValueError as exc:  # SceneError: zero cells, bad resolution
        raise AdapterError(f"map info: {exc}") from exc


def occupancy_grid_update_to_update(msg: Any) -> MapUpdate:
    """A map_msgs/OccupancyGridUpdate (``<map_topic>_updates``) as plain data; whether it
    fits the map is `sngnn_ros.estimator.map_patch.apply_update`'s to check.

    The message type is not imported here (map_msgs is optional): any object with its
    fields (header, x, y, width, height, data) will do.

    Raises:
        AdapterError: an empty frame, or data that are not a sequence of numbers.
    """
    frame, stamp_ns = header_of(msg.header, "map update")
    data = msg.data
    if isinstance(data, array.array) and data.typecode == "b":  # rclpy's int8[]: no copy
        cells: np.ndarray = np.frombuffer(data, dtype=np.int8) if len(data) \
            else np.zeros(0, np.int8)
    else:
        cells = np.asarray(data)
        if cells.dtype == object or cells.ndim > 1:
            raise AdapterError("map update: data is not a sequence of numbers")
    return MapUpdate(normalize_frame(frame), stamp_ns, int(msg.x), int(msg.y), int(msg.width),
                     int(msg.height), cells)
