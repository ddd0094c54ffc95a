"""The people and objects the network sees at one pose: the nearest ones.

SocNav1, which the model learned from, has at most 20 people and 9 objects in
a scene. Given more, a GAT does not degrade gracefully: the robot's attention
is a weighted mean over all of them and the room node counts them, so a
crowd dilutes the person next to the robot. With the shipped model, in a
random crowd of 100 people (one per square metre), a pose 0.25 m beside
someone scores 0.71 with everybody in the graph and 0.02 with the 20 nearest
(mean of 20 such poses, tools/crowds.py, docs/crowds.md).

So a scene with more people (or objects) than that is scored, at each pose,
as the scene of the `people` people and `objects` objects nearest to the
pose, with the interactions among them: the scene the model would have seen
had the labeller's room held only those. Scenes within the limits (every
SocNav1 scene) are scored exactly as before. Ties in distance go to the entity
listed first. Walking people's predicted positions (`Scene.predicted`) are
people to the network and compete for the places like the others.

The engine implements this per pose without building a graph per pose: the
rows of the others are switched off (csrc/gat_kernel.c `select_rows`; for its
torch path, `Nearest.switches`). `sub_scene` is the definition the engine is
tested against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .graph import Topology
from .scene import Scene

__all__ = ["SOCNAV1_MAX_OBJECTS", "SOCNAV1_MAX_PEOPLE", "Nearest", "entity_rows"]

SOCNAV1_MAX_PEOPLE = 20  # most people in one SocNav1 scene (training and dev splits)
SOCNAV1_MAX_OBJECTS = 9  # most objects


def _nearest(xy: NDArray[np.float64], poses: NDArray[np.float64], k: int) -> NDArray[np.bool_]:
    """(n, P): which of the points (n, 2) are among the k nearest to each pose (P, >= 2)."""
    n, n_p = len(xy), len(poses)
    if k <= 0 or n <= k:
        return np.ones((n, n_p), dtype=bool)
    dx = xy[:, 0:1] - poses[None, :, 0]
    dy = xy[:, 1:2] - poses[None, :, 1]
    d2 = dx * dx + dy * dy  # as the C kernel computes it, so that both order alike
    order = np.argsort(d2, axis=0, kind="stable")[:k]  # ties: the earlier entity
    keep = np.zeros((n, n_p), dtype=bool)
    keep[order, np.arange(n_p)[None, :]] = True
    return keep


def entity_rows(topo: Topology, rows: NDArray[np.int64],
                ) -> tuple[list[int], list[int], list[tuple[int, int, int]]]:
    """Of a plan's rows (node `rows[r]` at row r): each person's row and each object's,
    in their order, and each interaction node's row with its two parties' rows."""
    row_of = {int(n): r for r, n in enumerate(rows.tolist())}
    first, n_h, n_e = topo.first_entity, topo.n_humans, topo.ent_xy.shape[0]
    ent = [row_of[first + i] for i in range(n_e)]  # every entity is the robot's in-neighbour
    # transform 1's interaction nodes follow the entities (transform 2 has none)
    interactions = [(row_of[first + n_e + k], ent[a], ent[b])
                    for k, (a, b) in enumerate(topo.int_ends.tolist()) if first + n_e + k in row_of]
    return ent[:n_h], ent[n_h:], interactions


@dataclass(frozen=True)
class Nearest:
    """How many people and objects the network sees at one pose (0: all of them)."""

    people: int = SOCNAV1_MAX_PEOPLE
    objects: int = SOCNAV1_MAX_OBJECTS

    def __post_init__(self) -> None:
        if self.people < 0 or self.objects < 0:
            raise ValueError(f"nearest people and objects must be >= 0, got {self.people}, "
                             f"{self.objects}")

    def applies(self, n_people: int, n_objects: int) -> bool:
        """Whether a scene of this many people and objects is scored with fewer."""
        return 0 < self.people < n_people or 0 < self.objects < n_objects

    def keep(self, ent_xy: NDArray[np.float64], n_people: int,
             poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(H + O, P): which entities (people first, then objects, positions (H + O, 2))
        the network sees at each pose (P, 3)."""
        return np.vstack([_nearest(ent_xy[:n_people], poses, self.people),
                          _nearest(ent_xy[n_people:], poses, self.objects)])

    def switches(self, topo: Topology, rows: NDArray[np.int64], poses: NDArray[np.float64],
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """For the engine's torch path, at each pose (P, 3): the room node's features
        (1, P, 2) over the present people kept (distance to the closest, how many) and
        which of the plan's rows (nodes `rows`) are on (n0, P): the entities kept, the
        interactions between two of them, and every other node."""
        keep = self.keep(topo.ent_xy, topo.n_humans, poses)  # (H + O, P)
        n_pr = topo.n_present
        room = np.zeros((1, poses.shape[0], 2))
        if n_pr:
            xy = topo.ent_xy[:n_pr]
            dist = np.hypot(xy[:, 0:1] - poses[None, :, 0], xy[:, 1:2] - poses[None, :, 1])
            count = keep[:n_pr].sum(axis=0)
            closest = np.where(keep[:n_pr], dist, np.inf).min(axis=0)
            room[0, :, 0] = np.where(count > 0, closest, 0.0)
            room[0, :, 1] = count
        people, objects, interactions = entity_rows(topo, rows)
        on = np.ones((len(rows), poses.shape[0]), dtype=bool)
        on[people + objects] = keep
        for r, a, b in interactions:
            on[r] = on[a] & on[b]
        return room, on

    def sub_scene(self, scene: Scene, pose: NDArray[np.float64]) -> Scene:
        """The scene the network scores at `pose` (x, y, yaw): the nearest people and
        objects, in their order, and the interactions between those kept."""
        ents = scene.humans + scene.objects
        xy = np.array([(e.x, e.y) for e in ents], dtype=np.float64).reshape(-1, 2)
        keep = self.keep(xy, len(scene.humans), np.asarray(pose, dtype=np.float64)[None])[:, 0]
        n_h = len(scene.humans)
        humans = tuple(e for e, k in zip(scene.humans, keep[:n_h], strict=True) if k)
        objects = tuple(e for e, k in zip(scene.objects, keep[n_h:], strict=True) if k)
        ids = {e.id for e in humans + objects}
        first_predicted = n_h - scene.predicted
        predicted = int(np.count_nonzero(keep[first_predicted:n_h]))
        return Scene(humans, objects,
                     tuple(i for i in scene.interactions if i.a in ids and i.b in ids),
                     scene.room, predicted)
