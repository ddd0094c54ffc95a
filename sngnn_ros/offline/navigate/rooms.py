"""The rooms of `sngnn navigate --scenes`: a SocNav1 scene as a place a robot drives through.

A `RoomWorld` is one scene (`sngnn_ros.core.scene.Scene`, REP 103, in SocNav1's robot
frame, which the benchmark takes as its map frame) made ready for the planner and the
metrics (docs/navigation.md, "Rooms"):

- the planning grid: the room's bounding box and `margin` around it, at the node's map
  resolution, cells on multiples of it (as the node's grids);
- what is impassable for the robot's centre: outside the room polygon or closer than the
  robot's radius to a wall, within a person's body (``person_radius``, the crowd
  benchmark's 0.2 m, plus the robot's 0.25 m) or an object's (SocNav1 objects carry no
  size: each is a body of ``object_radius`` 0.3 m);
- the interactions as segments between their parties (two people, or a person and the
  object they use), by kind.

People stand as rated: the state the social map is given has no velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...core.costmap import GridGeometry
from ...core.scene import Scene
from ...estimator.pipeline import InteractionRef

__all__ = ["OBJECT", "PEOPLE", "RoomWorld", "Segment", "WorldSettings", "points_clear",
           "segment_distance", "segments_near"]

PEOPLE, OBJECT = "people", "object"  # the kinds of interaction: two people, a person and a thing


@dataclass(frozen=True)
class WorldSettings:
    resolution: float = 0.05  # [m/cell] the planning grid's (the node's map's)
    margin: float = 0.5  # [m] around the room's bounding box
    robot_radius: float = 0.25  # [m]
    person_radius: float = 0.2  # [m] a person's body (the crowd benchmark's)
    object_radius: float = 0.3  # [m] an object's body (SocNav1 objects have no size)


@dataclass(frozen=True)
class Segment:
    """An interaction between two parties, by entity id, and where they stand [m]."""

    kind: str  # PEOPLE or OBJECT
    a: int
    b: int
    p: tuple[float, float]
    q: tuple[float, float]


def segment_distance(xy: NDArray[np.float64], p: NDArray[np.float64],
                     q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance [m] of each point (N, 2) to each segment p[i]-q[i] (S, 2): (N, S)."""
    pq = (q - p)[None]  # (1, S, 2)
    rel = xy[:, None, :] - p[None]  # (N, S, 2)
    len2 = np.sum(pq * pq, axis=-1)
    t = np.clip(np.sum(rel * pq, axis=-1) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    return np.hypot(*np.moveaxis(rel - t[..., None] * pq, -1, 0))


def _window(centres: NDArray[np.float64], lo: float, hi: float, res: float) -> slice:
    """The cells whose centres lie in [lo - res, hi + res]: every cell whose centre is
    within lo..hi, and one more each side."""
    return slice(int(np.searchsorted(centres, lo - res)),
                 int(np.searchsorted(centres, hi + res, side="right")))


def segments_near(grid: GridGeometry, p: NDArray[np.float64], q: NDArray[np.float64],
                  radius: float) -> NDArray[np.float64]:
    """(height, width) each cell centre's distance [m] to the nearest segment p[i]-q[i]
    (S, 2), the same numbers as `segment_distance` over every cell, where that is at most
    `radius`; larger (+inf where no segment is near) elsewhere. Each segment is measured
    over the cells of its bounding box grown by `radius` only: every cell within `radius`
    of it lies there (a large hall's grid has millions of cells)."""
    cols, rows = grid.axes()
    out = np.full((grid.height, grid.width), np.inf)
    for a, b in zip(np.asarray(p, np.float64), np.asarray(q, np.float64), strict=True):
        lo, hi = np.minimum(a, b) - radius, np.maximum(a, b) + radius
        cs = _window(cols, lo[0], hi[0], grid.resolution)
        rs = _window(rows, lo[1], hi[1], grid.resolution)
        xx, yy = np.meshgrid(cols[cs], rows[rs])
        if xx.size:
            d = segment_distance(np.stack([xx.ravel(), yy.ravel()], axis=1), a[None], b[None])
            np.minimum(out[rs, cs], d.reshape(xx.shape), out=out[rs, cs])
    return out


def points_clear(grid: GridGeometry, xy: NDArray[np.float64],
                 radius: float) -> NDArray[np.bool_]:
    """(height, width) whether each cell centre is farther than `radius` [m] from every
    point (M, 2), each point measured over the cells of its square of side 2 `radius`
    only (`segments_near`)."""
    cols, rows = grid.axes()
    clear = np.ones((grid.height, grid.width), bool)
    for x, y in np.asarray(xy, np.float64).reshape(-1, 2):
        cs = _window(cols, x - radius, x + radius, grid.resolution)
        rs = _window(rows, y - radius, y + radius, grid.resolution)
        near = np.hypot(cols[cs][None, :] - x, rows[rs][:, None] - y)
        clear[rs, cs] &= near > radius
    return clear


class RoomWorld:
    """One scene made ready for the planner and the metrics (module docstring)."""

    def __init__(self, scene: Scene, settings: WorldSettings | None = None) -> None:
        settings = settings if settings is not None else WorldSettings()
        self.scene, self.settings = scene, settings
        res = float(np.float32(settings.resolution))  # as grid_for rounds it
        room = scene.room
        lo = np.floor((room.min(axis=0) - settings.margin) / res) * res
        hi = room.max(axis=0) + settings.margin
        w, h = (int(math.ceil(v)) for v in (hi - lo) / res)
        self.grid = GridGeometry(float(lo[0]), float(lo[1]), res, w, h)
        walls = segments_near(self.grid, room[:-1], room[1:], settings.robot_radius)
        free = self.grid.inside(room).reshape(h, w) & (walls >= settings.robot_radius)
        for entities, radius in ((scene.humans, settings.person_radius),
                                 (scene.objects, settings.object_radius)):
            if entities:
                xy = np.array([(e.x, e.y) for e in entities])
                free &= points_clear(self.grid, xy, radius + settings.robot_radius)
        self.blocked = ~free  # (h, w) impassable for the robot's centre
        #: the people as `SocialMap.costs` takes them (M, 5: x, y, vx, vy, yaw): standing
        self.people = np.array([(e.x, e.y, 0.0, 0.0, e.yaw) for e in scene.humans],
                               np.float64).reshape(-1, 5)
        self.segments = self._segments()

    def _segments(self) -> tuple[Segment, ...]:
        where = {e.id: (e.x, e.y) for e in self.scene.humans + self.scene.objects}
        humans = {e.id for e in self.scene.humans}
        out = []
        for it in self.scene.unique_interactions():
            if it.a in where and it.b in where:
                kind = PEOPLE if it.a in humans and it.b in humans else OBJECT
                out.append(Segment(kind, it.a, it.b, where[it.a], where[it.b]))
        return tuple(out)

    def links(self) -> tuple[InteractionRef, ...]:
        """The scene's interactions as the node's ``interactions`` input carries them (by
        index into the people and the objects), each pair once."""
        person = {e.id: k for k, e in enumerate(self.scene.humans)}
        thing = {e.id: k for k, e in enumerate(self.scene.objects)}
        out = []
        for s in self.segments:
            a, b = (s.a, s.b) if s.a in person else (s.b, s.a)
            if a in person and (b in person or b in thing):
                out.append(InteractionRef(person[a], person[b] if b in person else thing[b],
                                          b not in person))
        return tuple(out)

    def band(self, segments: tuple[tuple[tuple[float, float], tuple[float, float]], ...]
             ) -> NDArray[np.bool_]:
        """(height, width) the cells within one cell of any of these segments: a line no
        8-connected path crosses without entering it."""
        if not segments:
            return np.zeros_like(self.blocked)
        ends = np.asarray(segments, np.float64)
        res = self.grid.resolution
        return segments_near(self.grid, ends[:, 0], ends[:, 1], res) <= res
