"""What `sngnn navigate --scenes` measures of one robot path through a room task
(definitions and sources: docs/navigation.md, "Rooms: the metrics").

Beside the crowd benchmark's (`metrics`: success, time, SPL, stalled time, the nearest
person, the share of time within 0.5 m and 1.2 m of anyone, contact, heading changes,
jerk), per task run, from the positions at the control rate:

- ``crosses``: the path crosses the segment between two interacting parties (any
  interaction of the scene); ``crosses_people`` / ``crosses_object``: one between two
  people / between a person and the object they use; ``crosses_pair``: the task's own
  pair (for a control, two people who do not interact) — each 1 when any move of the path
  crosses such a segment, else 0 (`metrics.segments_cross`);
- ``o_space``: the share of time inside an interaction's space: for a pair, the disc
  whose diameter is the segment between them (the o-space of a vis-à-vis F-formation,
  Kendon 1990: the space the two share, looked into from both sides; for a person and the
  object of their activity, Rios-Martinez et al. 2015's activity space between them);
- ``front_1.2`` / ``behind_1.2``: the share of time within 1.2 m of someone with the
  robot in their front half (ahead of the line through their shoulders), and within
  1.2 m of someone but behind everyone that close.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .metrics import CONTACT_M, NEAR_M, motion_metrics, segments_cross
from .rooms import OBJECT, PEOPLE, RoomWorld
from .simulate import Trajectory
from .tasks import RoomTask

__all__ = ["ROOM_METRICS", "task_metrics"]

#: every metric of `task_metrics`, in the order tables list them
ROOM_METRICS = ("success", "timeout", "time_to_goal", "path_length", "spl", "stalled_s",
                "min_dist", "within_0.5", "within_1.2", "contact", "crosses",
                "crosses_people", "crosses_object", "crosses_pair", "o_space", "front_1.2",
                "behind_1.2", "heading_changes", "jerk")


def _crosses(xy: NDArray[np.float64], ends: NDArray[np.float64]) -> float:
    """1.0 when a move of the path `xy` (T, 2) crosses one of the segments (S, 2, 2)."""
    if not len(ends) or len(xy) < 2:
        return 0.0
    return float(any(segments_cross(xy[k - 1], xy[k], ends[:, 0], ends[:, 1]).any()
                     for k in range(1, len(xy))))


def _in_discs(xy: NDArray[np.float64], ends: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(T,) whether each position lies in one of the discs on the segments (S, 2, 2)."""
    if not len(ends):
        return np.zeros(len(xy), bool)
    centre = ends.mean(axis=1)  # (S, 2)
    radius = 0.5 * np.hypot(*(ends[:, 1] - ends[:, 0]).T)
    d = np.hypot(xy[:, None, 0] - centre[None, :, 0], xy[:, None, 1] - centre[None, :, 1])
    return (d < radius[None]).any(axis=1)


def _sides(xy: NDArray[np.float64], people: NDArray[np.float64]
           ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """(T,) the nearest person's distance, and whether the robot is within 1.2 m of someone
    in front of them / only behind those that close."""
    if not len(people):
        inf = np.full(len(xy), np.inf)
        return inf, np.zeros(len(xy), bool), np.zeros(len(xy), bool)
    dx = xy[:, None, 0] - people[None, :, 0]
    dy = xy[:, None, 1] - people[None, :, 1]
    d = np.hypot(dx, dy)
    ahead = dx * np.cos(people[None, :, 4]) + dy * np.sin(people[None, :, 4]) >= 0.0
    close = d < NEAR_M[1]
    front = (close & ahead).any(axis=1)
    return d.min(axis=1), front, close.any(axis=1) & ~front


def task_metrics(traj: Trajectory, task: RoomTask, world: RoomWorld) -> dict[str, float]:
    """The metrics of the module docstring for one robot path of `task`."""
    dt = float(traj.times[1] - traj.times[0]) if len(traj.times) > 1 else 1.0
    length = float(np.hypot(*np.diff(traj.xy, axis=0).T).sum())
    near, front, behind = _sides(traj.xy, world.people)
    stalled, chc, jerk = motion_metrics(traj.xy, dt, length)
    ok = float(traj.reached)
    segments = {kind: np.array([(s.p, s.q) for s in world.segments if s.kind == kind],
                               np.float64).reshape(-1, 2, 2) for kind in (PEOPLE, OBJECT)}
    every = np.concatenate([segments[PEOPLE], segments[OBJECT]])
    return {
        "success": ok, "timeout": 1.0 - ok,
        "time_to_goal": float(traj.times[-1] - traj.times[0]) if ok else math.nan,
        "path_length": length, "spl": ok * task.straight / max(length, task.straight),
        "stalled_s": stalled,
        "min_dist": float(near.min()) if np.isfinite(near).any() else math.nan,
        **{f"within_{r:g}": float((near < r).mean()) for r in NEAR_M},
        "contact": float((near < CONTACT_M).any()),
        "crosses": _crosses(traj.xy, every),
        "crosses_people": _crosses(traj.xy, segments[PEOPLE]),
        "crosses_object": _crosses(traj.xy, segments[OBJECT]),
        "crosses_pair": _crosses(traj.xy, np.array([task.ends], np.float64)),
        "o_space": float(_in_discs(traj.xy, every).mean()),
        "front_1.2": float(front.mean()), "behind_1.2": float(behind.mean()),
        "heading_changes": chc, "jerk": jerk,
    }
