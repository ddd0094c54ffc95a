"""Building maps for measuring `sngnn_ros.core.map_room`: Nav2's map.yaml + PGM, and rooms
drawn into a grid.

`load_map(yaml)` reads a map as map_server does in its trinary mode (the
image's darkest cells occupied 100, the lightest free 0, the rest unknown
-1; rows flipped so that row 0 is the lowest y). `draw_room(polygon)` draws
a room polygon into a map: the cells whose centres are inside free, the
cells around them occupied (the walls), the rest unknown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import GridGeometry
from ..core.map_room import OccupancyMap

__all__ = ["draw_room", "load_map", "read_pgm"]


def read_pgm(path: str | Path) -> NDArray[np.uint8]:
    """A binary (P5) 8-bit PGM image, row 0 at the top."""
    data = Path(path).read_bytes()
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:  # magic, width, height, maxval; comments start with '#'
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P5" or int(fields[3]) > 255:
        raise ValueError(f"{path}: not an 8-bit binary PGM")
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(data, dtype=np.uint8, count=w * h, offset=pos + 1).reshape(h, w)


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """A map_server map (map.yaml naming its image) in trinary mode (module doc)."""
    yaml_path = Path(yaml_path)
    meta: dict[str, str] = {}
    for line in yaml_path.read_text().splitlines():
        if ":" in line:
            key, value = line.split(":", 1)
            meta[key.strip()] = value.strip()
    image = read_pgm(yaml_path.parent / meta["image"])[::-1]
    occ = 1.0 - image / 255.0 if meta.get("negate", "0") == "0" else image / 255.0
    cells = np.full(image.shape, -1, dtype=np.int8)
    cells[occ > float(meta["occupied_thresh"])] = 100
    cells[occ < float(meta["free_thresh"])] = 0
    ox, oy = (float(v) for v in meta["origin"].strip("[]").split(",")[:2])
    grid = GridGeometry(ox, oy, float(meta["resolution"]), image.shape[1], image.shape[0])
    return OccupancyMap(grid, cells)


def draw_room(polygon: NDArray[np.float64], resolution: float = 0.05,
              margin_m: float = 1.0) -> OccupancyMap:
    """A map of one room: free inside `polygon` (M, 2), a wall of occupied cells around,
    unknown outside; cell corners on multiples of `resolution` (as the node's grids)."""
    lo = np.floor((polygon.min(axis=0) - margin_m) / resolution) * resolution
    hi = polygon.max(axis=0) + margin_m
    w, h = (int(v) for v in np.ceil((hi - lo) / resolution))
    grid = GridGeometry(float(lo[0]), float(lo[1]), resolution, w, h)
    closed = polygon if np.array_equal(polygon[0], polygon[-1]) else np.vstack([polygon,
                                                                                polygon[:1]])
    inside = grid.inside(closed).reshape(h, w)
    p = np.pad(inside, 1)
    wall = np.zeros_like(p)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            wall |= np.roll(np.roll(p, dr, axis=0), dc, axis=1)
    cells = np.full((h, w), -1, dtype=np.int8)
    cells[wall[1:-1, 1:-1]] = 100
    cells[inside] = 0
    return OccupancyMap(grid, cells)

