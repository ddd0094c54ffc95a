"""The room polygon as the model learned it: at most SocNav1's 20 corners.

Each side of the room's polygon is a wall node of the graph, linked to the
room node, whose attention averages over them. SocNav1 rooms have at most 20
corners, each side a real wall. A room polygon from a map or a floor plan
often has many more: straight walls cut into pieces, the steps of a wall
traced on an occupancy grid. The network then sees a room of many short
walls that it never learned from: an empty square room scores 0.986 at its
centre with 4 walls, 0.935 with the same sides cut into 100, and 0.78 traced
on a 0.05 m grid (docs/rooms.md, `tools/rooms.py`).

`room_as_learned` therefore

1. merges corners that lie on the straight line between their neighbours
   (within `COLLINEAR_M`): the same room, however its sides are divided;
2. if more than `max_corners` remain, removes one corner at a time, the one
   whose removal moves the boundary least (its distance to the segment that
   would replace its two sides; ties: the earlier corner), until
   `max_corners` remain.

SocNav1's own rooms are left as they are: none has more than 20 corners, and
none a corner within 2 mm of its neighbours' line (checked on both splits,
`test_room.py`).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["COLLINEAR_M", "LARGE_ROOM_M", "ROOM_CLIP_M", "ROOM_TOLERANCE_M",
           "SOCNAV1_MAX_CORNERS", "clip_to_box", "deviation", "is_clipped", "room_as_learned",
           "within_tolerance"]

SOCNAV1_MAX_CORNERS = 20  # SocNav1 rooms: closed polygons of up to 21 points
COLLINEAR_M = 1e-5  # [m] on a straight side: float32 points (Point32) of a wall up to ~80 m away
ROOM_TOLERANCE_M = 0.1  # [m] the node's default room_tolerance_m: two cells of a 0.05 m map
#: [m] a room more than this across (its bounding box's longer side) is larger than any of
#: SocNav1's: at most 15.7 m on both splits, but for one training scene of 111 m (01998 A);
#: the margin keeps rooms of about 16 m whole (the crowd benchmark's 16 m square)
LARGE_ROOM_M = 16.5
ROOM_CLIP_M = 12.0  # [m] the node's default room_clip_m: 95 % of SocNav1's rooms are within


def is_clipped(room: NDArray[np.float64], clip_m: float) -> bool:
    """Whether the network is given `room` (N, 2) [m] cut to a square of side `clip_m` [m]
    (0: never): a room larger than any of SocNav1's, more than `LARGE_ROOM_M` across."""
    return clip_m > 0 and len(room) > 0 and float(np.ptp(room, axis=0).max()) > LARGE_ROOM_M


def deviation(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    """Distance [m] from b to the segment a-c."""
    ux, uy = c[0] - a[0], c[1] - a[1]
    vx, vy = b[0] - a[0], b[1] - a[1]
    uu = ux * ux + uy * uy
    t = 0.0 if uu == 0.0 else min(1.0, max(0.0, (vx * ux + vy * uy) / uu))
    return math.hypot(vx - t * ux, vy - t * uy)


def room_as_learned(room: NDArray[np.float64], max_corners: int,
                    tolerance_m: float = 0.0) -> NDArray[np.float64]:
    """The corners of `room` (M, 2), closed (first point repeated) or not, that the
    network is given (module doc); `room` itself when nothing is merged or removed.

    `max_corners` 0 gives `room` as it is. A room with more than `max_corners`
    corners on distinct lines also loses every corner within `tolerance_m` of the
    segment that would replace its two sides (the steps and jitter of a traced
    wall), smallest first, before the count is cut. The result is never fewer than
    3 corners, in the room's order, closed if `room` was.
    """
    room = np.asarray(room, dtype=np.float64)
    if max_corners <= 0 or len(room) < 4:
        return room
    closed = bool(np.array_equal(room[0], room[-1]))
    corners = room[:-1] if closed else room
    n = len(corners)
    pts = [(float(x), float(y)) for x, y in corners]
    prev = [(i - 1) % n for i in range(n)]
    nxt = [(i + 1) % n for i in range(n)]
    version = [0] * n
    heap = [(deviation(pts[prev[i]], pts[i], pts[nxt[i]]), i, 0) for i in range(n)]
    heapq.heapify(heap)
    alive = [True] * n
    left = n
    over: bool | None = None  # more than max_corners once the straight sides are merged
    while heap and left > 3:
        d, i, v = heap[0]
        if not alive[i] or v != version[i]:
            heapq.heappop(heap)  # removed, or its neighbours changed since this entry
            continue
        if d > COLLINEAR_M:
            if over is None:
                over = left > max_corners
            if not over or (d > tolerance_m and left <= max_corners):
                break
        heapq.heappop(heap)
        alive[i] = False
        left -= 1
        p, q = prev[i], nxt[i]
        nxt[p], prev[q] = q, p
        for j in (p, q):
            version[j] += 1
            heapq.heappush(heap, (deviation(pts[prev[j]], pts[j], pts[nxt[j]]), j, version[j]))
    if left == n:
        return room
    kept = corners[np.array(alive)]
    return np.vstack([kept, kept[:1]]) if closed else kept


def _deviations(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """`deviation` of every corner of the ring `pts` (n, 2) from its two neighbours."""
    a, c = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
    u, v = c - a, pts - a
    uu = np.einsum("ij,ij->i", u, u)
    t = np.clip(np.einsum("ij,ij->i", v, u) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
    return np.hypot(*(v - t[:, None] * u).T)


def within_tolerance(room: NDArray[np.float64], tolerance_m: float) -> NDArray[np.float64]:
    """`room` (M, 2), closed or not, without the corners within `tolerance_m` [m] of the
    segment that would replace their two sides (the steps and jitter of a wall traced on a
    grid), in rounds: each round removes every other corner of each run of such corners
    (never two neighbours at once), until none is left; never fewer than 3 corners.

    A vectorised first pass for long outlines (work per round proportional to the
    corners); `room_as_learned` then cuts the count, smallest deviation first."""
    room = np.asarray(room, dtype=np.float64)
    closed = len(room) > 1 and bool(np.array_equal(room[0], room[-1]))
    pts = room[:-1] if closed else room
    while len(pts) > 3:
        cand = _deviations(pts) <= tolerance_m
        if not cand.any():
            break
        idx = np.arange(len(pts))
        starts = cand & ~np.roll(cand, 1)
        first = np.maximum.accumulate(np.where(starts, idx, 0 if not starts.any() else -1))
        first = np.where(first < 0, 0, first)  # a run from the end round to the start
        pick = cand & ((idx - first) % 2 == 0)
        if pick[0] and pick[-1]:
            pick[-1] = False
        drop = np.flatnonzero(pick)[:len(pts) - 3]
        keep = np.ones(len(pts), bool)
        keep[drop] = False
        pts = pts[keep]
    return np.vstack([pts, pts[:1]]) if closed else pts


def clip_to_box(room: NDArray[np.float64], x0: float, y0: float, x1: float,
                y1: float) -> NDArray[np.float64]:
    """The part of `room` (M, 2), closed or not, inside the box [x0, x1] × [y0, y1] [m]
    (Sutherland-Hodgman: a room the box cuts in two stays one polygon, joined along the
    box's edge), closed as `room` was; (0, 2) when nothing of it is inside."""
    room = np.asarray(room, dtype=np.float64)
    closed = len(room) > 1 and bool(np.array_equal(room[0], room[-1]))
    pts = room[:-1] if closed else room
    for axis, bound, keep_below in ((0, x0, False), (0, x1, True), (1, y0, False),
                                    (1, y1, True)):
        if len(pts) == 0:
            break
        q = np.roll(pts, -1, axis=0)
        side = pts[:, axis] - bound if not keep_below else bound - pts[:, axis]
        q_side = np.roll(side, -1)
        inside, q_inside = side >= 0, q_side >= 0
        t = np.divide(side, side - q_side, out=np.zeros_like(side), where=side != q_side)
        cross = pts + t[:, None] * (q - pts)
        cross[:, axis] = bound
        out = np.stack([pts, cross], axis=1)  # each edge: its start, then its crossing
        emit = np.stack([inside, inside != q_inside], axis=1)
        pts = out[emit]
    if len(pts) < 3:
        return np.zeros((0, 2))
    return np.vstack([pts, pts[:1]]) if closed else pts
