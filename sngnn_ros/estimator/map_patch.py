"""Partial updates of the building map (``<map_topic>_updates``), without ROS.

A mapper that publishes map_msgs/OccupancyGridUpdate sends a ``width x height``
patch of cells at cell ``(x, y)`` (column, row) of the map it published last,
row-major, values as in nav_msgs/OccupancyGrid. Nav2's StaticLayer
(``subscribe_to_updates: true``) writes such a patch into its copy of the map
and ignores one that does not fit the map or is in another frame;
`apply_update` does the same, and says why it refused one (`MapUpdateError`):

- no full map yet ('no_map'): a patch is relative to a map;
- a frame other than the map's ('frame');
- a patch not wholly inside the map, a negative corner included ('outside');
- data whose length is not ``width * height`` ('size');
- data that are not integers, or values outside -1..100 ('values').

A refused update changes nothing. An accepted one gives a *new* map (the old
one's cells are never written: a derivation may be reading them on another
thread) and the box of the cells that really changed (`ChangedCells`; None
when the patch wrote the values the map had). `MapRooms` decides from that box
which derived rooms the update touches (`overlaps`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry
from ..core.map_room import OccupancyMap

__all__ = ["ChangedCells", "Extent", "MapUpdate", "MapUpdateError", "apply_update", "overlaps",
           "region_extent", "window_extent"]

Extent = tuple[float, float, float, float]  # x0, y0, x1, y1 [m]


class MapUpdateError(ValueError):
    """An update that is not applied; the message says why (for the diagnostics).

    Attributes:
        kind: 'no_map', 'frame', 'outside', 'size' or 'values' (module doc).
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class MapUpdate:
    """One map_msgs/OccupancyGridUpdate as plain data (`msg_adapters`): the patch's corner
    cell (``x`` a column, ``y`` a row of the map), its size, its flat row-major data."""

    frame_id: str
    stamp_ns: int
    x: int
    y: int
    width: int
    height: int
    data: NDArray[np.generic]


@dataclass(frozen=True)
class ChangedCells:
    """The cells an update changed: rows ``row0 .. row1 - 1``, columns ``col0 .. col1 - 1``."""

    row0: int
    row1: int
    col0: int
    col1: int

    def extent(self, grid: GridGeometry) -> Extent:
        """The box [m] the changed cells cover in the map's frame."""
        r = grid.resolution
        return (grid.origin_x + self.col0 * r, grid.origin_y + self.row0 * r,
                grid.origin_x + self.col1 * r, grid.origin_y + self.row1 * r)


def apply_update(occupancy: OccupancyMap | None, frame_id: str,
                 update: MapUpdate) -> tuple[OccupancyMap, ChangedCells | None]:
    """The map with the patch written into it (module doc).

    Args:
        occupancy: the current map (None: no full map yet).
        frame_id: the current map's frame.

    Returns:
        (the new map, or `occupancy` itself when nothing changed; the changed cells).

    Raises:
        MapUpdateError: the update is refused (`kind` says why).
    """
    if occupancy is None:
        raise MapUpdateError("no_map", "a map update before any map: it patches a map, and "
                                       "none has been received")
    if update.frame_id != frame_id:
        raise MapUpdateError("frame", f"a map update in frame '{update.frame_id}', the map is "
                                      f"in '{frame_id}'")
    g = occupancy.grid
    x, y, w, h = update.x, update.y, update.width, update.height
    if min(x, y, w, h) < 0 or x + w > g.width or y + h > g.height:
        raise MapUpdateError("outside", f"a map update of {w} x {h} cells at cell ({x}, {y}) "
                                        f"does not fit the map of {g.width} x {g.height} cells")
    patch = _cells(update.data, w, h)
    old = occupancy.cells[y:y + h, x:x + w]
    differ = old != patch
    if not differ.any():
        return occupancy, None
    rows, cols = np.flatnonzero(differ.any(axis=1)), np.flatnonzero(differ.any(axis=0))
    cells = occupancy.cells.copy()  # copy on write: the old map may be in use
    cells[y:y + h, x:x + w] = patch
    cells.setflags(write=False)
    changed = ChangedCells(y + int(rows[0]), y + int(rows[-1]) + 1,
                           x + int(cols[0]), x + int(cols[-1]) + 1)
    return OccupancyMap(g, cells), changed


def _cells(data: NDArray[np.generic], width: int, height: int) -> NDArray[np.int8]:
    """The (height, width) patch, checked: integers of -1..100, exactly width * height."""
    flat = np.asarray(data).ravel()
    if flat.size != width * height:
        raise MapUpdateError("size", f"a map update of {width} x {height} cells carries "
                                     f"{flat.size} values")
    if flat.size and flat.dtype.kind not in "iu":
        bad = "NaN" if flat.dtype.kind == "f" and np.isnan(flat).any() else str(flat.dtype)
        raise MapUpdateError("values", f"a map update's data are not integers ({bad})")
    if flat.size and (int(flat.min()) < -1 or int(flat.max()) > 100):
        raise MapUpdateError("values", f"a map update's values must be -1..100 (occupancy, -1 "
                                       f"unknown), got {int(flat.min())} .. {int(flat.max())}")
    return flat.astype(np.int8).reshape(height, width)


def region_extent(region: GridGeometry) -> Extent:
    """The box [m] a grid (a derived room's window) covers."""
    return (region.origin_x, region.origin_y,
            region.origin_x + region.width * region.resolution,
            region.origin_y + region.height * region.resolution)


def window_extent(x: float, y: float, window_m: float, margin_m: float) -> Extent:
    """The square of side `window_m` (+ `margin_m` on each side) a derivation at (x, y) reads."""
    half = 0.5 * window_m + margin_m
    return (x - half, y - half, x + half, y + half)


def overlaps(a: Extent, b: Extent, eps: float) -> bool:
    """Whether two boxes share more than a border: more than `eps` [m] along both axes."""
    return a[0] < b[2] - eps and b[0] < a[2] - eps and a[1] < b[3] - eps and b[1] < a[3] - eps
