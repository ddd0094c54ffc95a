"""Bounded work for any input: what of a scene is kept before it is planned and scored.

SocNav1, which the model learned from, has at most 20 people and 9 objects
per scene; a tracker glitch or a mis-wired topic can send thousands, and the
cost of a map grows with the scene. Before a scene is built:

1. people and objects farther than ``relevance_radius_m`` from every point
   of the region being scored (the map's grid, or the poses of a service
   request) are dropped: the radius is chosen on the dev split so that no
   published cell changes (`radius_effect`, ``sngnn bounds``);
2. of the rest, at most ``max_people`` people and ``max_objects`` objects
   are kept, the ones nearest the region's centre (the robot, for a
   robot-centred map);
3. a room with more than ``max_room_vertices`` corners is refused (bounded
   work for the next step);
4. the room is given to the network as it learned rooms
   (`sngnn_ros.core.room.room_as_learned`): corners on straight sides merged
   and, past ``room_corners`` (SocNav1's 20), the steps within
   ``room_tolerance_m`` removed and the count cut, so that a polygon traced
   from a map scores like the room it outlines; a room larger than any of
   SocNav1's (`LARGE_ROOM_M` across) is given as its part within the
   square of side ``room_clip_m`` around the region's centre (the robot, for
   a robot-centred map), the size of room the network learned to judge: an
   empty 30 m hall would otherwise cost as a busy room does (docs/rooms.md).

Explicit interactions follow the kept entities (indices are remapped;
interactions with a dropped party are dropped).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..core.room import (
    ROOM_CLIP_M,
    ROOM_TOLERANCE_M,
    SOCNAV1_MAX_CORNERS,
    clip_to_box,
    is_clipped,
    room_as_learned,
    within_tolerance,
)
from ..core.scene import Entity, Scene
from .node_config import EstimatorConfig
from .pipeline import InputError, InteractionRef, Snapshot

__all__ = ["Bounds", "Region", "bound_snapshot", "radius_effect"]


@dataclass(frozen=True)
class Region:
    """An axis-aligned rectangle being scored [m], and the point whose neighbours are kept."""

    x0: float
    y0: float
    x1: float
    y1: float

    @classmethod
    def around(cls, xy: NDArray[np.float64]) -> Region:
        """The bounding box of points (n, 2) (e.g. a service request's poses)."""
        lo, hi = np.min(xy, axis=0), np.max(xy, axis=0)
        return cls(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def centre(self) -> tuple[float, float]:
        return 0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1)

    def distance(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance [m] of each point (n, 2) to the rectangle (0 inside)."""
        dx = np.maximum(np.maximum(self.x0 - xy[:, 0], xy[:, 0] - self.x1), 0.0)
        dy = np.maximum(np.maximum(self.y0 - xy[:, 1], xy[:, 1] - self.y1), 0.0)
        return np.hypot(dx, dy)


@dataclass(frozen=True)
class Bounds:
    """The limits (node parameters of the same names); 0 disables a limit."""

    relevance_radius_m: float
    max_people: int
    max_objects: int
    max_room_vertices: int
    room_corners: int = SOCNAV1_MAX_CORNERS
    room_tolerance_m: float = ROOM_TOLERANCE_M
    room_clip_m: float = ROOM_CLIP_M

    @classmethod
    def of(cls, cfg: EstimatorConfig) -> Bounds:
        """The node's limits in `cfg`."""
        return cls(cfg.relevance_radius_m, cfg.max_people, cfg.max_objects,
                   cfg.max_room_vertices, cfg.room_corners, cfg.room_tolerance_m,
                   cfg.room_clip_m)


def _keep(entities: Sequence[Entity], region: Region, radius: float,
          cap: int) -> tuple[list[int], int, int]:
    """Indices kept (in their original order), and how many were dropped by radius / by cap."""
    if not entities:
        return [], 0, 0
    xy = np.array([(e.x, e.y) for e in entities], dtype=np.float64)
    idx = np.arange(len(entities))
    if radius > 0:
        idx = idx[region.distance(xy) <= radius]
    far = len(entities) - len(idx)
    over = 0
    if cap > 0 and len(idx) > cap:
        cx, cy = region.centre
        d = np.hypot(xy[idx, 0] - cx, xy[idx, 1] - cy)
        idx = np.sort(idx[np.argsort(d, kind="stable")[:cap]])
        over = len(entities) - far - cap
    return [int(i) for i in idx], far, over


@lru_cache(maxsize=8)
def _learned(raw: bytes, shape: tuple[int, ...], corners: int,
             tolerance_m: float) -> NDArray[np.float64] | None:
    """`room_as_learned` of the room with these bytes (None: unchanged), once per room:
    a map's polygon arrives once and is in every snapshot after it."""
    room = np.frombuffer(raw, dtype=np.float64).reshape(shape)
    out = room_as_learned(room, corners, tolerance_m)
    if out is room:
        return None
    out.setflags(write=False)
    return out


@lru_cache(maxsize=8)
def _steps_removed(raw: bytes, shape: tuple[int, ...], tolerance_m: float
                   ) -> NDArray[np.float64]:
    """`within_tolerance` of the room with these bytes, once per room (a large room is clipped
    anew as the robot moves; its traced steps are removed once)."""
    out = within_tolerance(np.frombuffer(raw, dtype=np.float64).reshape(shape), tolerance_m)
    out.setflags(write=False)
    return out


def learned_room(room: NDArray[np.float64], bounds: Bounds,
                 centre: tuple[float, float] | None = None) -> NDArray[np.float64]:
    """The room the network is given (module doc, 4.), a large one clipped around `centre`
    [m] (None: never clipped); `room` itself when unchanged."""
    arr = np.ascontiguousarray(room, dtype=np.float64)
    if centre is not None and is_clipped(arr, bounds.room_clip_m):
        half = 0.5 * bounds.room_clip_m
        part = clip_to_box(_steps_removed(arr.tobytes(), arr.shape, bounds.room_tolerance_m),
                           centre[0] - half, centre[1] - half, centre[0] + half,
                           centre[1] + half)
        if len(part):  # (nothing of the room near the centre: the room as it is)
            return room_as_learned(part, bounds.room_corners, bounds.room_tolerance_m)
    if bounds.room_corners <= 0:
        return room
    out = _learned(arr.tobytes(), arr.shape, bounds.room_corners, bounds.room_tolerance_m)
    return room if out is None else out


def bound_snapshot(snap: Snapshot, region: Region,
                   bounds: Bounds) -> tuple[Snapshot, dict[str, int]]:
    """The snapshot with only what may matter for `region` (see the module docstring).

    Returns the new snapshot and the counts dropped: ``people_far``,
    ``people_over_cap``, ``objects_far``, ``objects_over_cap``.

    Raises:
        InputError('invalid'): the room has more than ``max_room_vertices`` corners.
    """
    n_vertices = len(snap.room)
    if bounds.max_room_vertices > 0 and n_vertices > bounds.max_room_vertices:
        raise InputError("invalid", f"the room has {n_vertices} corners, more than "
                                    f"max_room_vertices ({bounds.max_room_vertices}); "
                                    "simplify the polygon")
    room = learned_room(snap.room, bounds, region.centre)
    if room is not snap.room:
        snap = replace(snap, room=room)
    people, p_far, p_over = _keep(snap.people, region, bounds.relevance_radius_m,
                                  bounds.max_people)
    objects, o_far, o_over = _keep(snap.objects, region, bounds.relevance_radius_m,
                                   bounds.max_objects)
    dropped = {"people_far": p_far, "people_over_cap": p_over,
               "objects_far": o_far, "objects_over_cap": o_over}
    if not any(dropped.values()):
        return snap, dropped
    new_person = {old: new for new, old in enumerate(people)}
    new_object = {old: new for new, old in enumerate(objects)}
    refs = snap.interactions
    if refs is not None:
        kept = []
        for r in refs:
            others = new_object if r.other_is_object else new_person
            if r.person in new_person and r.other in others:
                kept.append(InteractionRef(new_person[r.person], others[r.other],
                                           r.other_is_object))
        refs = tuple(kept)
    return replace(snap, people=tuple(snap.people[i] for i in people),
                   objects=tuple(snap.objects[i] for i in objects), interactions=refs), dropped


# ------------------------------------------------------------ choosing the radius
def _without_far(scene: Scene, region: Region, radius: float) -> Scene:
    """The scene without the people and objects farther than `radius` from `region`
    (interactions with a dropped party dropped; ids kept)."""
    humans = tuple(scene.humans[i] for i in _keep(scene.humans, region, radius, 0)[0])
    objects = tuple(scene.objects[i] for i in _keep(scene.objects, region, radius, 0)[0])
    ids = {e.id for e in humans + objects}
    inters = tuple(i for i in scene.interactions if i.a in ids and i.b in ids)
    return Scene(humans, objects, inters, scene.room)


def radius_effect(scenes: Sequence[Scene], estimator: object, radii: Sequence[float],
                  size_m: float = 8.0, resolution: float = 0.1) -> list[dict[str, float]]:
    """What dropping entities beyond each radius does to each scene's published map.

    The map is the node's default: a `size_m` square grid centred on the robot
    (SocNav1 scenes are in the robot's frame: the robot at the origin, facing
    +x), every cell scored at the robot's heading, costs rounded to 0..100.
    Per radius: the scenes that lose an entity, the largest change of the
    compliance at the robot pose, the largest share of cells whose published
    cost changes, and the number of scenes with any changed cell.
    """
    from ..core.costmap import GridGeometry, HeadingPolicy, compute_costmap

    grid = GridGeometry.centred(0.0, 0.0, size_m, size_m, resolution)
    region = Region(grid.origin_x, grid.origin_y, grid.origin_x + grid.width * resolution,
                    grid.origin_y + grid.height * resolution)
    heading = HeadingPolicy.fixed(0.0)
    robot = np.zeros((1, 3))
    exact: dict[int, tuple[NDArray[np.int8], float]] = {}
    rows = []
    for radius in radii:
        affected = changed_scenes = 0
        max_dc = max_share = 0.0
        for k, scene in enumerate(scenes):
            bounded = _without_far(scene, region, radius)
            if len(bounded.humans) == len(scene.humans) and \
                    len(bounded.objects) == len(scene.objects):
                continue
            affected += 1
            if k not in exact:
                cm = compute_costmap(estimator, scene, grid, heading)  # type: ignore[arg-type]
                exact[k] = (cm.cost, float(estimator.score(scene, robot)[0]))  # type: ignore[attr-defined]
            cm = compute_costmap(estimator, bounded, grid, heading)  # type: ignore[arg-type]
            cost0, c0 = exact[k]
            share = float(np.mean(cm.cost != cost0))
            dc = abs(float(estimator.score(bounded, robot)[0]) - c0)  # type: ignore[attr-defined]
            max_dc, max_share = max(max_dc, dc), max(max_share, share)
            changed_scenes += share > 0
        rows.append({"radius_m": float(radius), "scenes": len(scenes),
                     "scenes_losing_entities": affected,
                     "max_abs_delta_compliance_at_robot": max_dc,
                     "max_share_changed_cells": max_share,
                     "scenes_with_changed_cells": changed_scenes})
    return rows
