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



def slam_hall(width_m: float = 20.0, height_m: float = 14.0, resolution: float = 0.05,
              shelves: bool = True, seed: int = 0) -> OccupancyMap:
    """A shop or depot floor as a SLAM run leaves it: one hall whose walls are ragged (their
    edge wanders by up to 3 cells, broken by gaps the laser saw through, free speckle
    beyond them), with specks of noise on the floor, a few pillars and, with `shelves`,
    rows of shelf blocks 0.8 m deep with aisles of 0.9 to 1.8 m between them (their
    outlines occupied, their insides unknown, some free as under a rack), unknown outside.
    The hall's lower left corner is at (1, 1) [m]."""
    rng = np.random.default_rng(seed)
    n = int(round(1.0 / resolution))  # 1 m margin of unknown
    w, h = int(round(width_m / resolution)), int(round(height_m / resolution))
    cells = np.full((h + 2 * n, w + 2 * n), -1, dtype=np.int8)
    cells[n:n + h, n:n + w] = 0

    def wander(length: int) -> NDArray[np.int64]:
        return np.clip(np.cumsum(rng.integers(-1, 2, length)), -3, 3)

    for side in range(4):  # bottom, top, left, right: a ragged wall 1-2 cells thick
        along = w if side < 2 else h
        off = wander(along)
        for i in range(along):
            depth = int(off[i])
            if side == 0:
                r0, c = n + depth, n + i
                cells[:r0, c] = -1
                cells[r0 - 2:r0, c] = 100
            elif side == 1:
                r1, c = n + h + depth, n + i
                cells[r1:, c] = -1
                cells[r1:r1 + 2, c] = 100
            elif side == 2:
                c0, r = n + depth, n + i
                cells[r, :c0] = -1
                cells[r, c0 - 2:c0] = 100
            else:
                c1, r = n + w + depth, n + i
                cells[r, c1:] = -1
                cells[r, c1:c1 + 2] = 100
    wall = cells == 100
    gaps = wall & (rng.random(cells.shape) < 0.08)  # the laser through the wall: free beyond
    for r, c in zip(*np.nonzero(gaps), strict=True):
        cells[r, c] = 0
        dr, dc = (1 if r > cells.shape[0] // 2 else -1), (1 if c > cells.shape[1] // 2 else -1)
        ray = int(rng.integers(1, 6))
        if abs(r - cells.shape[0] // 2) * w > abs(c - cells.shape[1] // 2) * h:
            cells[r + dr * np.arange(1, ray), c] = 0
        else:
            cells[r, c + dc * np.arange(1, ray)] = 0
    if shelves:
        depth, length = int(round(0.8 / resolution)), int(round(5.0 / resolution))
        r = n + int(round(2.0 / resolution))
        while r + depth < n + h - int(round(2.0 / resolution)):
            c = n + int(round(2.0 / resolution))
            while c + length < n + w - int(round(2.0 / resolution)):
                block = cells[r:r + depth, c:c + length]
                block[:] = 100
                block[2:-2, 2:-2] = 0 if rng.random() < 0.3 else -1
                c += length + int(round(rng.uniform(1.5, 3.0) / resolution))
            r += depth + int(round(rng.uniform(0.9, 1.8) / resolution))
    for _ in range(6):  # pillars of 0.4 m
        p = int(round(0.4 / resolution))
        r, c = rng.integers(n + p, n + h - 2 * p), rng.integers(n + p, n + w - 2 * p)
        cells[r:r + p, c:c + p] = 100
    floor = cells == 0
    speck = floor & (rng.random(cells.shape) < 0.002)
    cells[speck] = 100
    cells[floor & (rng.random(cells.shape) < 0.002)] = -1
    grid = GridGeometry(0.0, 0.0, resolution, cells.shape[1], cells.shape[0])
    return OccupancyMap(grid, cells)
