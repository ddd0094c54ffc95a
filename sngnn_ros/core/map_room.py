"""The room the robot is in, from a building's occupancy map (Nav2's `map`), without ROS.

`derive_room(occupancy, x, y, settings)` finds, in a square window of side
``window_m`` around the robot (the bound: a room larger than that is cut by
the window), the free space of the robot's room and its outline:

1. cells: free 0..64, occupied 65..100 (map_server's ``occupied_thresh``
   0.65), anything else unknown; unknown and occupied both stop free space;
2. doorways: (a) the free space is eroded by half ``door_width_m`` (an
   octagon of that radius): passages up to a door's width close, and each
   remaining piece of at least ``min_core_m2`` is a room's *core*;
   *furniture*, the closed shapes standing apart from the walls (with the
   pockets they enclose) that are less than ``furniture_m`` across (tables,
   beds, chair legs) or at least ``furniture_depth_m`` thick somewhere
   (shelves, racks, pallets, pillars: a wall is thinner), counts as free
   space here, so a passage beside furniture (an aisle) is not a doorway;
   (b) a gap of up to ``wall_gap_m`` between two straight, axis-aligned
   runs of inner wall (free space within 0.5 m on both sides: not the
   building's outline, so the mouth of an L- or U-shaped room stays open;
   at least ``wall_run_m`` long; the sides of thick furniture are no wall)
   in the same column or row is closed too: a wide opening in a partition
   wall (an archway, an open-plan kitchen) separates rooms when the wall on
   both sides of it is one line;
3. the robot's room: every free cell is given to the core nearest to it
   through free space (a wavefront from all cores at once, 4-neighbour
   steps), so corners and niches narrower than a door stay in their room
   and a doorway is split at its middle; the robot's room is the cells of
   its cell's core (a space with no core at all, e.g. a closet narrower
   than a door: the free space connected to the robot, cut at wall gaps);
4. furniture inside: every occupied or unknown pocket enclosed by the room
   (not touching the window's edge) is inside the room;
5. the outline along the cells' edges, as a closed polygon in the map's
   frame with corners only where it turns, cut to ``max_corners`` (the
   node's ``max_room_vertices``: the steps within ``tolerance_m`` first) so
   that the node never refuses it (`room_as_learned` later gives the network
   the room it outlines, as for any room).

A robot cell that is not free (localisation jitter against a wall) is moved
to the nearest free cell within ``snap_m``; beyond that `RoomError` says
whether the robot is in occupied or unknown space or outside the map
(`fallback_room` then gives a room of SocNav1's size around it). A robot on
a speck of floor smaller than any room (``min_core_m2``: free cells beyond a
SLAM map's wall) is in the room within ``snap_m``; one on a piece of
furniture's free middle (a rack the laser saw under) is in the room around
the furniture.

Work and memory are bounded by the window: at most ``(window_m /
resolution)²`` cells (a map finer than ``cell_m`` is pooled to ``cell_m``
first: a cell is occupied if any of its cells is, else free if any is), so
the time does not depend on the size of the map (``tools/map_rooms.py``).
Pure numpy (docs/rooms.md, "Rooms from the robot's map").
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .costmap import GridGeometry
from .room import ROOM_CLIP_M, ROOM_TOLERANCE_M, room_as_learned, within_tolerance

__all__ = ["DerivedRoom", "OccupancyMap", "RoomError", "RoomSettings", "derive_room",
           "fallback_room", "label_components", "trace_outline"]

OCCUPIED = 65  # map_server's occupied_thresh 0.65: 65..100 occupied, 0..64 free, else unknown
WALL_REACH_M = 0.5  # an inner wall has free space this close on both sides (thicker: outer)


class RoomError(ValueError):
    """No room can be derived for the robot; the message says why (for the diagnostics).

    Attributes:
        kind: 'outside' (beyond the map), 'occupied', 'unknown' (the robot's cell and
            every cell within snap_m), 'empty' (the map has no free cell near the robot).
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class RoomSettings:
    """How rooms are found (module doc); lengths [m], areas [m²]."""

    window_m: float = 34.0  # side of the square searched around the robot: a room it cuts
    #                        reaches 17 m from the robot, larger than SocNav1's (room_clip_m)
    door_width_m: float = 1.2  # passages up to this wide are doorways
    wall_gap_m: float = 3.5  # a gap up to this wide in one straight wall is an opening
    wall_run_m: float = 1.0  # shortest wall run on each side of such a gap
    min_core_m2: float = 1.0  # smaller cores (pockets behind furniture) are not rooms
    furniture_m: float = 3.0  # obstacles apart from the walls, smaller than this across, are
    #                           furniture: passages beside them are not doorways
    furniture_depth_m: float = 0.4  # so are those this thick (shelves, racks, pallets)
    snap_m: float = 0.5  # a robot cell that is not free: nearest free cell within this
    cell_m: float = 0.05  # finer maps are pooled to this resolution
    max_corners: int = 2000  # the outline is cut to this many (the node's max_room_vertices;
    #                          0: not cut), the steps within tolerance_m first
    tolerance_m: float = ROOM_TOLERANCE_M  # the node's room_tolerance_m
    fallback_m: float = ROOM_CLIP_M  # where no room is found: a square this wide (fallback_room)

    def __post_init__(self) -> None:
        vals = (self.window_m, self.door_width_m, self.wall_gap_m, self.wall_run_m,
                self.min_core_m2, self.furniture_m, self.furniture_depth_m, self.snap_m,
                self.cell_m, self.max_corners, self.tolerance_m, self.fallback_m)
        if not all(math.isfinite(v) and v >= 0 for v in vals) or self.window_m <= 0 \
                or self.cell_m <= 0 or (0 < self.max_corners < 3):
            raise ValueError(f"room settings must be finite, >= 0 (window, cell > 0, "
                             f"max_corners 0 or >= 3): {self}")


@dataclass(frozen=True)
class OccupancyMap:
    """An occupancy grid: `grid` and its (height, width) cells, row 0 at the lowest y,
    values as in nav_msgs/OccupancyGrid (0..100, -1 unknown)."""

    grid: GridGeometry
    cells: NDArray[np.int8]

    def __post_init__(self) -> None:
        if self.cells.shape != (self.grid.height, self.grid.width):
            raise ValueError(f"cells have shape {self.cells.shape}, the grid is "
                             f"{self.grid.height} x {self.grid.width}")


@dataclass(frozen=True)
class DerivedRoom:
    """The robot's room: its outline and the cells it covers (on the window `region`)."""

    polygon: NDArray[np.float64]  # (M, 2) closed (first point repeated) [m], map frame
    region: GridGeometry  # the window's cells
    inside: NDArray[np.bool_]  # (region.height, region.width): the room, furniture included

    def contains(self, x: float, y: float) -> bool:
        """Whether the point [m] lies in a cell of the room."""
        g = self.region
        c = math.floor((x - g.origin_x) / g.resolution)
        r = math.floor((y - g.origin_y) / g.resolution)
        return 0 <= r < g.height and 0 <= c < g.width and bool(self.inside[r, c])

    @property
    def area_m2(self) -> float:
        return float(self.inside.sum()) * self.region.resolution ** 2


# ------------------------------------------------------------ connected components
def _runs(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int64], ...]:
    """The horizontal runs of True: row, first column, column past the end (row order)."""
    h, w = mask.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    d = np.diff(padded.ravel())  # the zero columns keep runs from crossing rows
    first = np.flatnonzero(d == 1) + 1  # in the padded rows: the run's first cell
    past = np.flatnonzero(d == -1) + 1  # and the cell past its end
    return first // (w + 2), first % (w + 2) - 1, past % (w + 2) - 1


def _roots(n: int, a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
    """The smallest node of each node's connected component, of n nodes joined by the
    edges a[i] - b[i]: roots hooked to the smaller root across every edge, then paths
    halved until each node points at its root, until no edge joins two roots."""
    root = np.arange(n)
    while True:
        ra, rb = root[a], root[b]
        apart = ra != rb
        if not apart.any():
            return root
        np.minimum.at(root, np.maximum(ra[apart], rb[apart]), np.minimum(ra[apart], rb[apart]))
        while True:
            up = root[root]
            if np.array_equal(up, root):
                break
            root = up


def label_components(mask: NDArray[np.bool_], eight: bool = False) -> tuple[NDArray[np.int32],
                                                                           int]:
    """Connected components of `mask` (4- or 8-neighbour): labels 1..n (0 off), and n.

    Runs of each row are joined with the overlapping runs of the next row
    (the union of runs by `_roots`: work proportional to the runs, not the cells).
    """
    rows, starts, ends = _runs(mask)
    n = len(rows)
    labels = np.zeros(mask.shape, dtype=np.int32)
    if n == 0:
        return labels, 0
    big = mask.shape[1] + 4
    key_s, key_e = rows * big + starts, rows * big + ends
    slack = 1 if eight else 0
    lo = np.searchsorted(key_e, (rows + 1) * big + starts - slack, side="right")
    hi = np.searchsorted(key_s, (rows + 1) * big + ends + slack, side="left")
    count = np.maximum(hi - lo, 0)
    a = np.repeat(np.arange(n), count)  # each pair of overlapping runs in consecutive rows
    b = np.repeat(lo, count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count,
                                                                      count)
    roots = _roots(n, a, b)
    _, compact = np.unique(roots, return_inverse=True)
    lengths = ends - starts
    flat = np.repeat(rows * mask.shape[1] + starts, lengths) + (
        np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths))
    labels.ravel()[flat] = np.repeat(compact + 1, lengths)
    return labels, int(compact.max()) + 1


# ------------------------------------------------------------------ morphology
def _erode(mask: NDArray[np.bool_], steps: int) -> NDArray[np.bool_]:
    """`mask` eroded `steps` times, alternating 4- and 8-neighbour steps (an octagon)."""
    m = mask.copy()
    for k in range(steps):
        p = np.pad(m, 1)
        out = m & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
        if k % 2:
            out &= p[:-2, :-2] & p[:-2, 2:] & p[2:, :-2] & p[2:, 2:]
        m = out
    return m


def _beside(free: NDArray[np.bool_], reach: int) -> NDArray[np.bool_]:
    """Cells with a free cell within `reach` cells to their left and within `reach` to their
    right (in the same row)."""
    h, w = free.shape
    csum = np.zeros((h, w + 1), dtype=np.int32)
    csum[:, 1:] = np.cumsum(free, axis=1)
    cols = np.arange(w)
    left = csum[:, cols] - csum[:, np.maximum(cols - reach, 0)]
    right = csum[:, np.minimum(cols + 1 + reach, w)] - csum[:, cols + 1]
    return (left > 0) & (right > 0)


def _wall_gaps(occupied: NDArray[np.bool_], free: NDArray[np.bool_], run: int, gap: int,
               reach: int) -> NDArray[np.bool_]:
    """Cells closing a gap of up to `gap` cells between two runs of inner wall (free space
    within `reach` cells on both sides: not an outer wall) of at least `run` cells in the
    same column (one cell of offset tolerated)."""
    inner = occupied & _beside(free, reach)
    wide = inner.copy()
    wide[:, 1:] |= inner[:, :-1]
    wide[:, :-1] |= inner[:, 1:]
    cols, s, e = _runs(wide.T)  # vertical runs: column, first row, row past the end
    long = (e - s) >= run
    cols, s, e = cols[long], s[long], e[long]
    out = np.zeros_like(occupied)
    nxt = np.flatnonzero((cols[1:] == cols[:-1]) & (s[1:] - e[:-1] <= gap))
    for k in nxt:
        out[e[k]:s[k + 1], cols[k]] = True
    return out


def _nearest_cores(free: NDArray[np.bool_], cores: NDArray[np.int32]) -> NDArray[np.int32]:
    """Each free cell labelled with the core nearest to it through free space (0: none).

    A wavefront from all cores at once, one 4-neighbour step per pass, the passes taking
    the directions +row, -row, +column, -column in turn: a cell reached in one pass from
    two cores goes to the one on the side of the earlier direction. Each pass moves only
    the cells labelled since the last pass in its direction (work proportional to the
    cells, not to the cells times the wave's length)."""
    h, w = free.shape
    W = w + 2
    ok = np.zeros((h + 2, W), dtype=bool)
    ok[1:-1, 1:-1] = free
    lab = np.zeros((h + 2, W), dtype=np.int32)
    lab[1:-1, 1:-1] = np.where(free, cores, 0)
    ok, lab = ok.ravel(), lab.ravel()
    ok &= lab == 0  # still to label
    steps = (W, -W, 1, -1)
    recent = deque([np.zeros(0, np.int64)] * 3 + [np.flatnonzero(lab)], maxlen=4)
    k = 0
    while any(len(a) for a in recent):
        src = np.concatenate(recent)
        dst = src + steps[k]
        take = ok[dst]
        dst, src = dst[take], src[take]
        lab[dst] = lab[src]
        ok[dst] = False
        recent.append(dst)
        k = (k + 1) % 4
    return lab.reshape(h + 2, W)[1:-1, 1:-1]


def _furniture(blocked: NDArray[np.bool_], size: int, depth: int) -> NDArray[np.bool_]:
    """The closed shapes standing apart from the walls: the pieces of `blocked` (8-neighbour)
    that do not touch the edge, each with the pockets it encloses, that are less than `size`
    cells across (their bounding box's diagonal) or at least `depth` cells thick somewhere
    (an octagon that wide fits in them)."""
    lab, n = label_components(blocked, eight=True)
    if n == 0:
        return np.zeros_like(blocked)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    standing = (lab > 0) & ~np.isin(lab, edge)
    around, _ = label_components(~standing)  # 4-neighbour: a ring closed by diagonal steps
    edge = np.unique(np.concatenate([around[0], around[-1], around[:, 0], around[:, -1]]))
    shapes = standing | ((around > 0) & ~np.isin(around, edge))  # with their pockets
    lab, n = label_components(shapes, eight=True)
    if n == 0:
        return shapes
    at = np.flatnonzero(lab)
    rr, cc = at // lab.shape[1], at % lab.shape[1]
    ids = lab.ravel()[at]
    big = np.iinfo(np.int64).max
    r_lo = np.full(n + 1, big)
    c_lo = np.full(n + 1, big)
    r_hi = np.full(n + 1, -1)
    c_hi = np.full(n + 1, -1)
    np.minimum.at(r_lo, ids, rr)
    np.minimum.at(c_lo, ids, cc)
    np.maximum.at(r_hi, ids, rr)
    np.maximum.at(c_hi, ids, cc)
    keep = np.hypot(r_hi - r_lo + 1, c_hi - c_lo + 1) < size
    keep[np.unique(lab[_erode(shapes, depth // 2)])] = True
    keep[0] = False
    return keep[lab]


def _fill_holes(room: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """`room` with every pocket not connected (8-neighbour) to the edge added."""
    outside, _ = label_components(~room, eight=True)
    edge = np.unique(np.concatenate([outside[0], outside[-1], outside[:, 0], outside[:, -1]]))
    return room | ~np.isin(outside, edge[edge > 0])


def _no_pinches(room: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """`room` with a cell added wherever two of its cells touch only at a corner, so that
    its outline is a simple loop."""
    m = room.copy()
    for _ in range(16):
        a, b, c, d = m[:-1, :-1], m[:-1, 1:], m[1:, :-1], m[1:, 1:]
        pinch = (a & d & ~b & ~c) | (b & c & ~a & ~d)
        if not pinch.any():
            break
        m[:-1, :-1] |= pinch  # cell a of each pinched 2 x 2 block
    return m


# --------------------------------------------------------------------- outline
# Boundary edges of a cell, by direction k (0 E, 1 N, 2 W, 3 S in x = column, y = row): the
# cell is on the edge's left (counter-clockwise), its neighbour across the edge outside.
_DIRS = ((0, 1), (1, 0), (0, -1), (-1, 0))  # (row, column) step of direction k
_START = ((0, 0), (0, 1), (1, 1), (1, 0))  # the edge's first corner, from the cell's lower left


def trace_outline(inside: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The outer outline of one 4-connected region, along the cells' edges: (M, 2) corners
    in cell units (x = column, y = row of the cells' corners), counter-clockwise, a corner
    only where the outline turns, not closed.

    Each boundary edge is followed by the next one with the region on its left, turning
    left before going straight before turning right: where two cells of the region touch
    only at a corner the outline turns back around the cell it follows (the region is
    4-connected), so it passes that corner twice and always closes. Work is proportional
    to the cells (building the edges) and to the outline's length (following them)."""
    h, w = inside.shape
    m = np.zeros((h + 2, w + 2), dtype=bool)
    m[1:-1, 1:-1] = inside
    W = w + 2
    flat = m.ravel()
    step = [dr * W + dc for dr, dc in _DIRS]
    cells = np.flatnonzero(flat)
    if not len(cells):
        raise ValueError("trace_outline: the region is empty")
    succ = np.full(flat.size * 4, -1, dtype=np.int64)
    n_edges = 0
    for k in range(4):
        d, n = step[k], step[(k + 1) % 4]  # ahead, and the left normal
        c = cells[~flat[cells - n]]  # cells with edge k (the cell to its right is outside)
        a = c + d  # the cell ahead
        left = ~flat[a]  # nothing ahead: turn left around the same cell
        straight = ~left & ~flat[a - n]
        right = ~left & ~straight
        nxt = np.empty_like(c)
        nxt[left] = c[left] * 4 + (k + 1) % 4
        nxt[straight] = a[straight] * 4 + k
        nxt[right] = (a[right] - n) * 4 + (k - 1) % 4
        succ[c * 4 + k] = nxt
        n_edges += len(c)
    start = int(cells[0]) * 4  # the lowest row's first cell, its lower edge: the outer outline
    loop = [start]
    e = int(succ[start])
    while e != start:
        loop.append(e)
        e = int(succ[e])
        if len(loop) > n_edges:  # cannot happen: each edge has one successor and one
            raise RuntimeError("trace_outline: the outline does not close")  # predecessor
    edges = np.array(loop, dtype=np.int64)
    k = edges % 4
    turn = k != np.roll(k, 1)
    cell, k = edges[turn] // 4, k[turn]
    offset = np.array(_START)[k]
    return np.column_stack([cell % W + offset[:, 1], cell // W + offset[:, 0]]).astype(
        np.float64) - 1.0


# ------------------------------------------------------------------- the room
def _window(occ: OccupancyMap, x: float, y: float,
            s: RoomSettings) -> tuple[NDArray[np.int8], GridGeometry]:
    """The cells within window_m / 2 of the robot (pooled to cell_m) and their grid."""
    g = occ.grid
    col = math.floor((x - g.origin_x) / g.resolution)
    row = math.floor((y - g.origin_y) / g.resolution)
    if not (0 <= row < g.height and 0 <= col < g.width):
        raise RoomError("outside", f"the robot at ({x:.2f}, {y:.2f}) is outside the map "
                                   f"({g.width} x {g.height} cells from ({g.origin_x:g}, "
                                   f"{g.origin_y:g}) at {g.resolution:g} m)")
    k = max(1, int(s.cell_m / g.resolution + 1e-9))  # pooling factor
    half = max(1, int(round(0.5 * s.window_m / g.resolution)) // k) * k
    r0, c0 = max(0, (row - half) // k * k), max(0, (col - half) // k * k)
    r1, c1 = min(g.height, row + half), min(g.width, col + half)
    cells = _pooled(np.asarray(occ.cells[r0:r1, c0:c1]), k)
    region = GridGeometry(g.origin_x + c0 * g.resolution, g.origin_y + r0 * g.resolution,
                          g.resolution * k, cells.shape[1], cells.shape[0])
    return cells, region


def _pooled(cells: NDArray[np.int8], k: int) -> NDArray[np.int8]:
    """`cells` in blocks of k x k: occupied if any of a block's cells is, else free if any
    is, else unknown (-1)."""
    if k <= 1:
        return cells
    hh, ww = -(-cells.shape[0] // k) * k, -(-cells.shape[1] // k) * k
    pad = np.full((hh, ww), -1, dtype=np.int8)
    pad[:cells.shape[0], :cells.shape[1]] = cells
    blocks = pad.reshape(hh // k, k, ww // k, k)
    is_occ = (blocks >= OCCUPIED).any(axis=(1, 3))
    is_free = ((blocks >= 0) & (blocks < OCCUPIED)).any(axis=(1, 3))
    return np.where(is_occ, 100, np.where(is_free, 0, -1)).astype(np.int8)


def _square(occ: OccupancyMap, x: float, y: float,
            s: RoomSettings) -> tuple[NDArray[np.int8], GridGeometry, int, int]:
    """The cells of the fallback_m square around the robot (pooled to cell_m; unknown where
    it is off the map), their grid, and the robot's cell (row, column) in it."""
    g = occ.grid
    k = max(1, int(s.cell_m / g.resolution + 1e-9))
    half = max(1, int(round(0.5 * s.fallback_m / g.resolution)) // k) * k
    col = math.floor((x - g.origin_x) / g.resolution) // k * k
    row = math.floor((y - g.origin_y) / g.resolution) // k * k
    cells = np.full((2 * half, 2 * half), -1, dtype=np.int8)
    r0, c0 = row - half, col - half
    a, b = max(r0, 0), max(c0, 0)
    e, f = min(r0 + 2 * half, g.height), min(c0 + 2 * half, g.width)
    if e > a and f > b:
        cells[a - r0:e - r0, b - c0:f - c0] = occ.cells[a:e, b:f]
    region = GridGeometry(g.origin_x + c0 * g.resolution, g.origin_y + r0 * g.resolution,
                          g.resolution * k, 2 * half // k, 2 * half // k)
    return _pooled(cells, k), region, half // k, half // k


def _robot_cell(free: NDArray[np.bool_], cells: NDArray[np.int8], region: GridGeometry,
                x: float, y: float, snap_m: float) -> tuple[int, int]:
    r = min(region.height - 1, math.floor((y - region.origin_y) / region.resolution))
    c = min(region.width - 1, math.floor((x - region.origin_x) / region.resolution))
    if free[r, c]:
        return r, c
    n = int(snap_m / region.resolution)
    rr, cc = np.mgrid[max(0, r - n):r + n + 1, max(0, c - n):c + n + 1]
    rr, cc = rr.ravel(), cc.ravel()
    ok = (rr < region.height) & (cc < region.width)
    rr, cc = rr[ok], cc[ok]
    d2 = (rr - r) ** 2 + (cc - c) ** 2
    near = free[rr, cc] & (d2 <= n * n)
    if near.any():
        best = np.flatnonzero(near)[np.argmin(d2[near])]
        return int(rr[best]), int(cc[best])
    what = "occupied" if cells[r, c] >= OCCUPIED else "unknown"
    kind = "empty" if not free.any() else what
    raise RoomError(kind, f"the robot at ({x:.2f}, {y:.2f}) is in {what} space of the map, "
                          f"no free cell within {snap_m:g} m"
                    + (" (no free cell in the window at all)" if kind == "empty" else ""))


def _nearest(mask: NDArray[np.bool_], r: int, c: int) -> tuple[int, int]:
    """The cell of `mask` nearest (r, c) (itself when none is)."""
    at = np.flatnonzero(mask)
    if not len(at):
        return r, c
    rr, cc = at // mask.shape[1], at % mask.shape[1]
    k = int(np.argmin((rr - r) ** 2 + (cc - c) ** 2))
    return int(rr[k]), int(cc[k])


def _open_space(cells: NDArray[np.int8], free: NDArray[np.bool_], s: RoomSettings,
                res: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The free space cut at the wall gaps, and the furniture standing in it (module doc,
    2.), on a window at `res` [m/cell]."""
    run, gap = max(1, round(s.wall_run_m / res)), round(s.wall_gap_m / res)
    reach = max(1, round(WALL_REACH_M / res))
    depth = round(s.furniture_depth_m / res)
    walls = (cells >= OCCUPIED) & ~_furniture(~free, 0, depth)  # a rack's sides are no wall
    gaps = _wall_gaps(walls, free, run, gap, reach)
    gaps |= _wall_gaps(walls.T, free.T, run, gap, reach).T
    open_space = free & ~gaps
    return open_space, _furniture(~open_space, round(s.furniture_m / res), depth)


def _room_of(free: NDArray[np.bool_], open_space: NDArray[np.bool_],
             furniture: NDArray[np.bool_], r: int, c: int, s: RoomSettings,
             res: float) -> NDArray[np.bool_]:
    """The cells of the room of cell (r, c) (module doc, 2.-3.)."""
    cores, n = label_components(_erode(open_space | furniture,
                                       round(0.5 * s.door_width_m / res)) & open_space)
    if n:
        sizes = np.bincount(cores.ravel(), minlength=n + 1)
        small = sizes < s.min_core_m2 / (res * res)
        small[0] = True
        cores[small[cores]] = 0
    nearest = _nearest_cores(free, cores)
    if nearest[r, c] > 0:
        return nearest == nearest[r, c]
    comp, _ = label_components(open_space if open_space[r, c] else free)  # no core: its free
    room = comp == comp[r, c]  # space, cut at the wall gaps
    if room.sum() * res * res < s.min_core_m2:  # a speck of floor beyond a wall: the room
        n = int(s.snap_m / res)  # within snap_m, as for a robot in the wall
        box = (slice(max(0, r - n), r + n + 1), slice(max(0, c - n), c + n + 1))
        rr, cc = _nearest(nearest[box] > 0, r - box[0].start, c - box[1].start)
        rr, cc = rr + box[0].start, cc + box[1].start
        if nearest[rr, cc] > 0 and (rr - r) ** 2 + (cc - c) ** 2 <= n * n:
            return nearest == nearest[rr, cc]
    return room


def _outlined(room: NDArray[np.bool_], region: GridGeometry, s: RoomSettings) -> DerivedRoom:
    """The room of these cells with its furniture inside (module doc, 4.-5.), its outline
    cut to max_corners."""
    inside = _no_pinches(_fill_holes(room))
    res = region.resolution
    corners = trace_outline(inside)
    polygon = np.column_stack([region.origin_x + corners[:, 0] * res,
                               region.origin_y + corners[:, 1] * res])
    if 0 < s.max_corners < len(polygon):  # what the node takes (max_room_vertices)
        polygon = room_as_learned(within_tolerance(polygon, s.tolerance_m), s.max_corners,
                                  s.tolerance_m)
    return DerivedRoom(np.vstack([polygon, polygon[:1]]), region, inside)


def derive_room(occ: OccupancyMap, x: float, y: float,
                settings: RoomSettings = RoomSettings()) -> DerivedRoom:
    """The room of the robot at (x, y) [m, map frame] (module doc).

    Raises:
        RoomError: the robot is outside the map, or in occupied or unknown space with
            no free cell within ``snap_m``.
    """
    if not (math.isfinite(x) and math.isfinite(y)):
        raise RoomError("outside", f"the robot position ({x}, {y}) is not finite")
    cells, region = _window(occ, x, y, settings)
    res = region.resolution
    free = (cells >= 0) & (cells < OCCUPIED)
    r, c = _robot_cell(free, cells, region, x, y, settings.snap_m)
    open_space, furniture = _open_space(cells, free, settings, res)
    if furniture[r, c]:  # on a pallet's free middle: the room is the floor around it
        r, c = _nearest(open_space & ~furniture, r, c)
    return _outlined(_room_of(free, open_space, furniture, r, c, settings, res), region,
                     settings)


def fallback_room(occ: OccupancyMap, x: float, y: float,
                  settings: RoomSettings = RoomSettings()) -> DerivedRoom:
    """Where `derive_room` finds no room (the robot off the map, or in occupied or unknown
    space: not yet mapped, a localisation error): the square of side ``fallback_m``
    around the robot, the room size the network learned to judge, cut by the map's walls:
    its cells that are not occupied and are connected to the robot's (unknown ones count
    as floor), the whole square when the robot's own cell is occupied.

    Raises:
        RoomError: the position is not finite.
    """
    if not (math.isfinite(x) and math.isfinite(y)):
        raise RoomError("outside", f"the robot position ({x}, {y}) is not finite")
    cells, region, r, c = _square(occ, x, y, settings)
    floor = cells < OCCUPIED
    if floor[r, c]:
        comp, _ = label_components(floor)
        room = comp == comp[r, c]
    else:
        room = np.ones_like(floor)
    return _outlined(room, region, settings)
