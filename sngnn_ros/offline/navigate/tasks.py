"""The task rule of `sngnn navigate --scenes`: in a SocNav1 scene, cross the room through a pair.

Fixed before any layer was compared on it, and independent of every layer
(docs/navigation.md, "Rooms: the task rule"). A SocNav1-format file is read scene by
scene, each scenario once (the first line of an ``identifier``; the file's other lines
are other raters' labels of the same scene). In each scene the robot must cross the
room through the middle of a *pair*, where the pair is one of:

- ``people``: two people who interact (a link of the scene, in either direction);
- ``object``: a person and the object they use (a person–object link);
- ``control``: two people who do not interact (no link between them, and no chain of
  links joins them: not one group) and stand 0.8–3 m apart, as interacting people do;
  passing between them disturbs no conversation, so a layer that sees interactions has
  no reason to avoid it more than personal spaces do.

For a pair with ends p and q, midpoint m and unit normal n (p → q turned left), the
start is m − d_s · n and the goal m + d_g · n, each d the largest of 3.0, 2.75, ...,
1.0 m that puts the point inside the room, at least 0.4 m from every wall and 0.6 m
from every person's and object's centre, and d_s + d_g ≥ 3 m (the straight line
between them crosses the pair's segment at m). A pair becomes a task only when a path
exists that crosses no interaction of the scene (nor, for a control, the pair's own
segment) and no body: the planner's grid with a band of cells along every such segment
made impassable (`RoomWorld.band`). Per scene at most one task of each kind: the
scene's first pair of that kind that makes one (links in the file's order; control
pairs by the people's order).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core.scene import LabelledScene, Scene, points_in_polygon
from .planner import plan_path
from .rooms import OBJECT, PEOPLE, RoomWorld, WorldSettings, segment_distance

__all__ = ["CONTROL", "KINDS", "RoomTask", "TaskRule", "room_tasks"]

CONTROL = "control"
KINDS = (PEOPLE, OBJECT, CONTROL)


@dataclass(frozen=True)
class TaskRule:
    """Which pairs become tasks, and where start and goal are (module docstring)."""

    reach: tuple[float, ...] = (3.0, 2.75, 2.5, 2.25, 2.0, 1.75, 1.5, 1.25, 1.0)  # [m] from
    #                                                        the midpoint, the largest that fits
    min_distance: float = 3.0  # [m] start to goal at least
    wall_clearance: float = 0.4  # [m] start and goal at least this far from every wall
    body_clearance: float = 0.6  # [m] ... and from every person's and object's centre
    control_span: tuple[float, float] = (0.8, 3.0)  # [m] a control pair's distance apart


@dataclass(frozen=True)
class RoomTask:
    """One task: cross `scene` from `start_xy` to `goal_xy` [m] through the pair (a, b)."""

    identifier: str  # the scene's SocNav1 identifier
    kind: str  # PEOPLE, OBJECT or CONTROL
    a: int  # the pair's entity ids
    b: int
    ends: tuple[tuple[float, float], tuple[float, float]]  # where a and b stand [m]
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    scene: Scene

    def key(self) -> dict[str, Any]:
        """The fields that name this task in its records (`episodes.record_key`)."""
        return {"folder": self.kind, "task": f"{self.identifier}/{self.a}-{self.b}"}

    @property
    def straight(self) -> float:
        return math.dist(self.start_xy, self.goal_xy)


def _groups(scene: Scene) -> dict[int, int]:
    """Each entity id's group: entities joined by a chain of links share one."""
    group = {e.id: e.id for e in scene.humans + scene.objects}

    def root(i: int) -> int:
        while group[i] != i:
            i = group[i]
        return i

    for it in scene.interactions:
        if it.a in group and it.b in group:
            group[max(root(it.a), root(it.b))] = min(root(it.a), root(it.b))
    return {i: root(i) for i in group}


def _pairs(scene: Scene, world: RoomWorld, rule: TaskRule) -> Iterable[tuple[str, int, int]]:
    """(kind, a, b) of every candidate pair, links first (in order), then the controls."""
    for s in world.segments:
        yield s.kind, s.a, s.b
    group = _groups(scene)
    lo, hi = rule.control_span
    people = scene.humans
    for i, p in enumerate(people):
        for q in people[i + 1:]:
            if group[p.id] != group[q.id] and lo <= math.hypot(p.x - q.x, p.y - q.y) <= hi:
                yield CONTROL, p.id, q.id


def _clear(world: RoomWorld, xy: np.ndarray, rule: TaskRule) -> bool:
    """Whether a start or goal may be at `xy` (module docstring)."""
    room = world.scene.room
    if not points_in_polygon(xy[None], room)[0]:
        return False
    if segment_distance(xy[None], room[:-1], room[1:]).min() < rule.wall_clearance:
        return False
    bodies = [(e.x, e.y) for e in world.scene.humans + world.scene.objects]
    return not bodies or float(np.hypot(*(np.array(bodies) - xy).T).min()) >= rule.body_clearance


def _ends(world: RoomWorld, p: np.ndarray, q: np.ndarray, rule: TaskRule
          ) -> tuple[np.ndarray, np.ndarray] | None:
    """Start and goal through the middle of p-q, or None where either has no place."""
    u = (q - p) / np.hypot(*(q - p))
    n, m = np.array([-u[1], u[0]]), 0.5 * (p + q)
    reach = []
    for sign in (-1.0, 1.0):
        d = next((d for d in rule.reach if _clear(world, m + sign * d * n, rule)), None)
        if d is None:
            return None
        reach.append(d)
    if sum(reach) < rule.min_distance:
        return None
    return m - reach[0] * n, m + reach[1] * n


def _avoidable(world: RoomWorld, start: np.ndarray, goal: np.ndarray,
               extra: tuple[tuple[tuple[float, float], tuple[float, float]], ...]) -> bool:
    """Whether a path from start to goal crosses no interaction, nor the `extra` segments."""
    walls = world.band(tuple((s.p, s.q) for s in world.segments) + extra)
    costs = np.where(world.blocked | walls, np.inf, 1.0)
    # only whether a path exists: any complete search of the same moves answers alike, and
    # the A* search, led by the goal, opens far fewer cells of a large hall than Dijkstra's
    return plan_path(world.grid, costs, tuple(start), tuple(goal), "astar") is not None


def _tasks_of(ls: LabelledScene, rule: TaskRule, settings: WorldSettings) -> list[RoomTask]:
    """The scene's tasks, at most one of each kind (module docstring)."""
    scene = ls.scene
    if not scene.humans:
        return []
    world = RoomWorld(scene, settings)
    where = {e.id: (e.x, e.y) for e in scene.humans + scene.objects}
    out: dict[str, RoomTask] = {}
    for kind, a, b in _pairs(scene, world, rule):
        if kind in out:
            continue
        p, q = np.array(where[a]), np.array(where[b])
        if np.hypot(*(q - p)) < 1e-6:
            continue
        ends = _ends(world, p, q, rule)
        if ends is None:
            continue
        extra = ((where[a], where[b]),) if kind == CONTROL else ()
        if not _avoidable(world, *ends, extra):
            continue
        start, goal = ((float(v[0]), float(v[1])) for v in ends)
        out[kind] = RoomTask(ls.identifier, kind, a, b, (where[a], where[b]), start, goal,
                             scene)
    return [out[k] for k in KINDS if k in out]


def room_tasks(scenes: Sequence[LabelledScene], rule: TaskRule = TaskRule(),
               settings: WorldSettings | None = None) -> list[RoomTask]:
    """Every task of `scenes` (a SocNav1 file's, in its order), each scenario once."""
    settings = settings if settings is not None else WorldSettings()
    seen: set[str] = set()
    out: list[RoomTask] = []
    for ls in scenes:
        if ls.identifier in seen:
            continue
        seen.add(ls.identifier)
        out.extend(_tasks_of(ls, rule, settings))
    return out
