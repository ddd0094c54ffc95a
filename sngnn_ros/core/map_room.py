"""The room the robot is in, from a building's occupancy map (Nav2's `map`), without ROS.

`derive_room(occupancy, x, y, settings)` finds, in a square window of side
``window_m`` around the robot (the bound: a room larger than that is cut by
the window), the free space of the robot's room and its outline:

1. cells: free 0..64, occupied 65..100 (map_server's ``occupied_thresh``
   0.65), anything else unknown; unknown and occupied both stop free space;
2. doorways: (a) the free space is eroded by half ``door_width_m`` (an
   octagon of that radius): passages up to a door's width close, and each
   remaining piece of at least ``min_core_m2`` is a room's *core*;
   obstacles that stand apart from the walls and are less than
   ``furniture_m`` across (tables, beds, chair legs) count as free space
   here, so a passage beside furniture is not a doorway;
   (b) a gap of up to ``wall_gap_m`` between two straight, axis-aligned
   runs of inner wall (free space within 0.5 m on both sides: not the
   building's outline, so the mouth of an L- or U-shaped room stays open;
   at least ``wall_run_m`` long) in the same column or row is closed too:
   a wide opening in a partition wall (an archway, an open-plan kitchen)
   separates rooms when the wall on both sides of it is one line;
3. the robot's room: every free cell is given to the core nearest to it
   through free space (a wavefront from all cores at once, 4-neighbour
   steps), so corners and niches narrower than a door stay in their room
   and a doorway is split at its middle; the robot's room is the cells of
   its cell's core (a space with no core at all, e.g. a closet narrower
   than a door: the free space connected to the robot, cut at wall gaps);
4. furniture inside: every occupied or unknown pocket enclosed by the room
   (not touching the window's edge) is inside the room;
5. the outline along the cells' edges, as a closed polygon in the map's
   frame with corners only where it turns (`room_as_learned` later gives
   the network the room it outlines, as for any room).

A robot cell that is not free (localisation jitter against a wall) is moved
to the nearest free cell within ``snap_m``; beyond that `RoomError` says
whether the robot is in occupied or unknown space or outside the map.

Work and memory are bounded by the window: at most ``(window_m /
resolution)²`` cells (a map finer than ``cell_m`` is pooled to ``cell_m``
first: a cell is occupied if any of its cells is, else free if any is), so
the time does not depend on the size of the map (``tools/map_rooms.py``).
Pure numpy (docs/rooms.md, "Rooms from the robot's map").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .costmap import GridGeometry

__all__ = ["DerivedRoom", "OccupancyMap", "RoomError", "RoomSettings", "derive_room",
           "label_components", "trace_outline"]

OCCUPIED = 65  # map_server's occupied_thresh 0.65: 65..100 occupied, 0..64 free, else unknown
WALL_REACH_M = 0.5  # an inner wall has free space this close on both sides (thicker: outer)
MAX_CORNERS = 4000  # bound of the traced outline (a window's perimeter in steps)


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

    window_m: float = 24.0  # side of the square searched around the robot
    door_width_m: float = 1.2  # passages up to this wide are doorways
    wall_gap_m: float = 3.5  # a gap up to this wide in one straight wall is an opening
    wall_run_m: float = 1.0  # shortest wall run on each side of such a gap
    min_core_m2: float = 1.0  # smaller cores (pockets behind furniture) are not rooms
    furniture_m: float = 3.0  # obstacles apart from the walls, smaller than this across, are
    #                           furniture: passages beside them are not doorways
    snap_m: float = 0.5  # a robot cell that is not free: nearest free cell within this
    cell_m: float = 0.05  # finer maps are pooled to this resolution

    def __post_init__(self) -> None:
        vals = (self.window_m, self.door_width_m, self.wall_gap_m, self.wall_run_m,
                self.min_core_m2, self.furniture_m, self.snap_m, self.cell_m)
        if not all(math.isfinite(v) and v >= 0 for v in vals) or self.window_m <= 0 \
                or self.cell_m <= 0:
            raise ValueError(f"room settings must be finite, >= 0 (window, cell > 0): {self}")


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
    d = np.diff(padded, axis=1)
    rs, cs = np.nonzero(d == 1)
    _, ce = np.nonzero(d == -1)
    return rs.astype(np.int64), cs.astype(np.int64), ce.astype(np.int64)


def label_components(mask: NDArray[np.bool_], eight: bool = False) -> tuple[NDArray[np.int32],
                                                                           int]:
    """Connected components of `mask` (4- or 8-neighbour): labels 1..n (0 off), and n.

    Runs of each row are joined with the overlapping runs of the next row
    (union-find over runs: work proportional to the runs, not the cells).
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
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for k in np.flatnonzero(hi > lo):
        for j in range(int(lo[k]), int(hi[k])):
            a, b = find(int(k)), find(j)
            if a != b:
                parent[max(a, b)] = min(a, b)
    roots = np.array([find(i) for i in range(n)])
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
    """Each free cell labelled with the core nearest to it through free space (0: none)."""
    lab = np.where(free, cores, 0).astype(np.int32)
    for _ in range(free.size):  # at most one step per cell; stops when nothing changes
        todo = free & (lab == 0)
        grown = False
        for sl_to, sl_from in (((slice(1, None), slice(None)), (slice(None, -1), slice(None))),
                               ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
                               ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                               ((slice(None), slice(None, -1)), (slice(None), slice(1, None)))):
            src = lab[sl_from]
            take = todo[sl_to] & (src > 0)
            if take.any():
                lab[sl_to][take] = src[take]
                todo[sl_to][take] = False
                grown = True
        if not grown:
            break
    return lab


def _furniture(blocked: NDArray[np.bool_], size: int) -> NDArray[np.bool_]:
    """The pieces of `blocked` (8-neighbour) that do not touch the edge and whose bounding
    box is less than `size` cells across (its diagonal)."""
    lab, n = label_components(blocked, eight=True)
    if n == 0:
        return np.zeros_like(blocked)
    rr, cc = np.nonzero(lab)
    ids = lab[rr, cc]
    big = np.iinfo(np.int64).max
    r_lo = np.full(n + 1, big)
    c_lo = np.full(n + 1, big)
    r_hi = np.full(n + 1, -1)
    c_hi = np.full(n + 1, -1)
    np.minimum.at(r_lo, ids, rr)
    np.minimum.at(c_lo, ids, cc)
    np.maximum.at(r_hi, ids, rr)
    np.maximum.at(c_hi, ids, cc)
    h, w = blocked.shape
    small = np.hypot(r_hi - r_lo + 1, c_hi - c_lo + 1) < size
    small &= (r_lo > 0) & (c_lo > 0) & (r_hi < h - 1) & (c_hi < w - 1)
    small[0] = False
    return small[lab]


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
def trace_outline(inside: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The outer outline of one 4-connected region without pinches, along the cells' edges:
    (M, 2) corners in cell units (x = column, y = row of the cells' corners),
    counter-clockwise, a corner only where the outline turns, not closed."""
    h, w = inside.shape
    m = np.zeros((h + 2, w + 2), dtype=bool)
    m[1:-1, 1:-1] = inside
    W = w + 3  # vertices per row of the padded grid's corners
    nxt = np.full((h + 3) * W, -1, dtype=np.int64)
    r, c = np.nonzero(m)
    for off_r, off_c, a, b in ((-1, 0, (0, 0), (0, 1)), (0, 1, (0, 1), (1, 1)),
                               (1, 0, (1, 1), (1, 0)), (0, -1, (1, 0), (0, 0))):
        edge = ~m[r + off_r, c + off_c]
        rr, cc = r[edge], c[edge]
        nxt[(rr + a[0]) * W + cc + a[1]] = (rr + b[0]) * W + cc + b[1]
    start = int(np.flatnonzero(nxt >= 0).min())  # the lowest row's first corner: outer
    loop = [start]
    at = int(nxt[start])
    while at != start and len(loop) <= nxt.size:
        loop.append(at)
        at = int(nxt[at])
    v = np.array(loop, dtype=np.int64)
    pts = np.column_stack([v % W, v // W]).astype(np.float64) - 1.0
    d_in = pts - np.roll(pts, 1, axis=0)
    d_out = np.roll(pts, -1, axis=0) - pts
    turn = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0] != 0
    return pts[turn]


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
    cells = np.asarray(occ.cells[r0:r1, c0:c1])
    if k > 1:
        hh, ww = -(-cells.shape[0] // k) * k, -(-cells.shape[1] // k) * k
        pad = np.full((hh, ww), -1, dtype=np.int8)
        pad[:cells.shape[0], :cells.shape[1]] = cells
        blocks = pad.reshape(hh // k, k, ww // k, k)
        is_occ = (blocks >= OCCUPIED).any(axis=(1, 3))
        is_free = ((blocks >= 0) & (blocks < OCCUPIED)).any(axis=(1, 3))
        cells = np.where(is_occ, 100, np.where(is_free, 0, -1)).astype(np.int8)
    region = GridGeometry(g.origin_x + c0 * g.resolution, g.origin_y + r0 * g.resolution,
                          g.resolution * k, cells.shape[1], cells.shape[0])
    return cells, region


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
    run, gap = max(1, round(settings.wall_run_m / res)), round(settings.wall_gap_m / res)
    reach = max(1, round(WALL_REACH_M / res))
    occupied = cells >= OCCUPIED
    gaps = _wall_gaps(occupied, free, run, gap, reach)
    gaps |= _wall_gaps(occupied.T, free.T, run, gap, reach).T
    open_space = free & ~gaps
    furniture = _furniture(~open_space, round(settings.furniture_m / res))
    cores, n = label_components(_erode(open_space | furniture,
                                       round(0.5 * settings.door_width_m / res)) & open_space)
    if n:
        sizes = np.bincount(cores.ravel(), minlength=n + 1)
        small = sizes < settings.min_core_m2 / (res * res)
        small[0] = True
        cores[small[cores]] = 0
    nearest = _nearest_cores(free, cores)
    if nearest[r, c] > 0:
        room = nearest == nearest[r, c]
    else:  # no core reaches the robot: its free space, cut at the wall gaps
        comp, _ = label_components(open_space if open_space[r, c] else free)
        room = comp == comp[r, c]
    inside = _no_pinches(_fill_holes(room))
    corners = trace_outline(inside)
    polygon = np.column_stack([region.origin_x + corners[:, 0] * res,
                               region.origin_y + corners[:, 1] * res])
    if len(polygon) > MAX_CORNERS:  # bounded work for the rule that follows
        from .room import room_as_learned
        polygon = room_as_learned(polygon, MAX_CORNERS, res)
    return DerivedRoom(np.vstack([polygon, polygon[:1]]), region, inside)
