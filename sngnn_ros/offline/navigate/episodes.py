"""The replayed crowd and the episode rule of `sngnn navigate` (docs/navigation.md).

A sequence in the ``obsmat.txt`` form (`sngnn_ros.offline.walkers.read_obsmat`)
becomes a `Crowd`: every person's annotated positions and velocities on one
time axis, annotation k at ``k * annotation_s`` seconds, read at any time by
linear interpolation between two consecutive annotations (a person is present
only between their first and last annotation, and not across a gap).

An `Episode` replaces one walker by the robot. `episodes` applies the rule
(`EpisodeRule`, defaults documented there and in docs/navigation.md) to every
person of a sequence, once each, from their first annotation:

- the walker is annotated at every step from their first annotation to
  `steps` steps later (the goal is where they are then);
- they cover at least `min_distance` [m] in a straight line from start to goal;
- at least `min_near` other people come within `near_m` [m] of the walker at
  the same instant during those steps (a crowd to pass, not an empty scene).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..walkers import annotation_step

__all__ = ["Crowd", "Episode", "EpisodeRule", "crowd_of", "episodes", "read_groups",
           "record_key"]

HEADING_SPEED = 0.2  # [m/s] slower people keep their last heading (the node's tracker rule)


@dataclass(frozen=True)
class EpisodeRule:
    """Which walkers become episodes, and how long each runs."""

    steps: int = 12  # annotation steps from start to goal (4.8 s at 0.4 s)
    min_distance: float = 3.0  # [m] straight start-to-goal distance at least this
    near_m: float = 2.0  # [m] "near the walker": closer than this at the same instant
    min_near: int = 2  # at least this many other people come near the walker
    annotation_s: float = 0.4  # [s] time between annotations (the shared sequences')


@dataclass(frozen=True)
class Crowd:
    """People on one time axis: (N, K) arrays, NaN where person n is not annotated at step k.

    Attributes:
        ids: the obsmat person id of each row (N,).
        xy: positions [m] (N, K, 2); vel: the annotated velocities [m/s] (N, K, 2).
        yaw: heading [rad] (N, K): of the velocity above `HEADING_SPEED`, else the last one.
        dt: time between annotation steps [s].
        groups: pairs of row indices of people who walk together (groups.txt).
    """

    ids: NDArray[np.int64]
    xy: NDArray[np.float64]
    vel: NDArray[np.float64]
    yaw: NDArray[np.float64]
    dt: float
    groups: tuple[tuple[int, int], ...] = ()

    def at(self, t: float, without: int = -1) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The rows present at time `t` [s] (all but `without`) and their state (M, 5):
        x, y [m], vx, vy [m/s], yaw [rad], interpolated linearly between annotations."""
        k = t / self.dt
        lo = int(math.floor(k))
        if lo < 0 or lo >= self.xy.shape[1]:
            return np.zeros(0, np.int64), np.zeros((0, 5))
        hi = min(lo + 1, self.xy.shape[1] - 1)
        w = k - lo
        if w < 1e-9:
            hi, w = lo, 0.0
        state = np.concatenate([(1 - w) * self.xy[:, lo] + w * self.xy[:, hi],
                                (1 - w) * self.vel[:, lo] + w * self.vel[:, hi],
                                self.yaw[:, lo, None]], axis=1)
        rows = np.flatnonzero(np.isfinite(state[:, :4]).all(axis=1))
        rows = rows[rows != without]
        return rows, state[rows]


@dataclass(frozen=True)
class Episode:
    """The robot in place of person row `walker` of `crowd`, from step `start` for the rule's
    steps; `start_xy` / `goal_xy` [m] are where the walker was then."""

    folder: str
    walker: int
    person: int  # the walker's obsmat id
    start: int  # annotation step
    steps: int
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    speed: float  # [m/s] the walker's mean speed over the episode (their path / its time)

    def key(self) -> dict[str, Any]:
        """The fields that name this episode in its records (`record_key` reads them)."""
        return {"folder": self.folder, "person": self.person, "start": self.start}

    def walk(self, crowd: Crowd) -> NDArray[np.float64]:
        """The walker's own annotated positions over the episode (steps + 1, 2)."""
        return crowd.xy[self.walker, self.start:self.start + self.steps + 1]


def record_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """The episode a record of `sngnn navigate` is of: its (folder, person, start), or for a
    room task (`tasks.RoomTask.key`) its (kind, task)."""
    if "task" in record:
        return record["folder"], record["task"]
    return record["folder"], record["person"], record["start"]


def read_groups(path: str | Path) -> list[tuple[int, ...]]:
    """The groups of a groups.txt (one group a line, person ids); [] when there is none."""
    path = Path(path)
    if not path.is_file():
        return []
    return [tuple(int(float(v)) for v in line.split()) for line in
            path.read_text().splitlines() if len(line.split()) > 1]


def crowd_of(rows: NDArray[np.float64], groups: list[tuple[int, ...]] = (),
             annotation_s: float = 0.4) -> Crowd:
    """The `Crowd` of obsmat rows (n, 8); `groups` as `read_groups` gives them."""
    step = annotation_step(rows[:, 0])
    first = rows[:, 0].min()
    k = np.rint((rows[:, 0] - first) / step).astype(np.int64)
    ids, n = np.unique(rows[:, 1].astype(np.int64), return_inverse=True)
    shape = (len(ids), int(k.max()) + 1)
    xy = np.full((*shape, 2), np.nan)
    vel = np.full((*shape, 2), np.nan)
    xy[n, k] = rows[:, [2, 4]]
    vel[n, k] = rows[:, [5, 7]]
    row_of = {int(i): r for r, i in enumerate(ids)}
    pairs = tuple((row_of[a], row_of[b]) for g in groups for i, a in enumerate(g)
                  for b in g[i + 1:] if a in row_of and b in row_of)
    return Crowd(ids, xy, vel, _headings(vel), annotation_s, pairs)


def _headings(vel: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, K) heading of the velocity where faster than HEADING_SPEED, else the last such
    heading (the first one before that; 0 for a person who never moves); NaN where absent."""
    yaw = np.arctan2(vel[..., 1], vel[..., 0])
    moving = np.hypot(vel[..., 0], vel[..., 1]) > HEADING_SPEED
    out = np.full(yaw.shape, np.nan)
    for r in range(len(yaw)):
        idx = np.flatnonzero(moving[r])
        if not len(idx):
            out[r] = 0.0
            continue
        last = np.maximum.accumulate(np.where(moving[r], np.arange(yaw.shape[1]), -1))
        out[r] = yaw[r, np.where(last < 0, idx[0], last)]
    out[np.isnan(vel[..., 0])] = np.nan
    return out


def episodes(crowd: Crowd, rule: EpisodeRule = EpisodeRule(), folder: str = "") -> list[Episode]:
    """The episodes of one sequence (the module docstring's rule), in person-row order."""
    out: list[Episode] = []
    present = np.isfinite(crowd.xy[..., 0])
    for r in range(len(crowd.ids)):
        steps = np.flatnonzero(present[r])
        start = int(steps[0])
        end = start + rule.steps
        if end >= present.shape[1] or not present[r, start:end + 1].all():
            continue
        walk = crowd.xy[r, start:end + 1]
        if math.dist(walk[0], walk[-1]) < rule.min_distance:
            continue
        gap = np.hypot(*(crowd.xy[:, start:end + 1] - walk[None]).transpose(2, 0, 1))
        gap[r] = np.inf
        if int((np.nanmin(np.where(np.isnan(gap), np.inf, gap), axis=1) < rule.near_m).sum()) \
                < rule.min_near:
            continue
        length = float(np.hypot(*np.diff(walk, axis=0).T).sum())
        out.append(Episode(folder, r, int(crowd.ids[r]), start, rule.steps,
                           (float(walk[0, 0]), float(walk[0, 1])),
                           (float(walk[-1, 0]), float(walk[-1, 1])),
                           length / (rule.steps * crowd.dt)))
    return out
