"""Who interacts with whom, inferred from where people stand and face.

Trackers give positions and headings of people, rarely their interactions,
yet the SNGNN graph has a node for each interaction (people in a
conversation, a person using a TV). This module supplies a simple geometric
rule for them, with no ROS and no model:

- two humans interact when they are closer than ``hh_distance`` [m] **and
  each** faces the other within ``facing_angle`` [rad] (the angle between a
  person's yaw and the bearing to the other person);
- a human interacts with an object when closer than ``ho_distance`` [m] and
  the human faces the object within ``facing_angle`` (the object's own
  orientation does not matter: a person looks at a TV, not the other way round).

Human-human interactions are listed in both directions (a -> b and b -> a),
as SocNav1 does; a human-object interaction once, human -> object. A human
may be in several interactions (a group of three, or talking while next to a
table).

The defaults (3.0 m, 2.0 m, 30 deg) were chosen on SocNav1's training split
by how well the shipped model scores its scenes with inferred instead of the
hand-made links (`sngnn interactions --data FILE` measures that and the
rule's precision and recall; the figures are in docs/node.md). SocNav1 puts
conversation partners up to ~3.5 m apart and facing each other almost
exactly; a 20 deg cone did slightly better on it, 30 deg is kept for trackers
whose headings are noisier than generated ones.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import replace

from .scene import Entity, Interaction, Scene

__all__ = ["HH_DISTANCE", "HO_DISTANCE", "FACING_DEG", "faces", "infer_interactions",
           "link_agreement", "with_inferred_interactions"]

HH_DISTANCE = 3.0  # [m] default: two people closer than this, facing each other, interact
HO_DISTANCE = 2.0  # [m] default: a person this close to an object, facing it, uses it
FACING_DEG = 30.0  # [deg] default half-angle of the facing cone


def _wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def faces(viewer: Entity, target: Entity, facing_angle: float) -> bool:
    """True when `target` lies within `facing_angle` [rad] of `viewer`'s yaw."""
    dx, dy = target.x - viewer.x, target.y - viewer.y
    if dx == 0.0 and dy == 0.0:
        return True  # same spot: no bearing to judge, count it as facing
    bearing = math.atan2(dy, dx)
    return abs(_wrap(bearing - viewer.yaw)) <= facing_angle


def infer_interactions(
    humans: Sequence[Entity],
    objects: Sequence[Entity] = (),
    hh_distance: float = HH_DISTANCE,
    ho_distance: float = HO_DISTANCE,
    facing_angle: float = math.radians(FACING_DEG),
) -> tuple[Interaction, ...]:
    """Interactions implied by the geometry of `humans` and `objects` (see module doc).

    Args:
        humans, objects: entities with positions [m] and yaws [rad] in one frame.
        hh_distance: a pair of humans closer than this [m] may interact; 0 disables.
        ho_distance: a human closer than this [m] to an object may use it; 0 disables.
        facing_angle: half-width [rad] of the cone, around a human's yaw, in
            which the other party must lie (0..pi).

    Returns:
        Human-human pairs in both directions, then human -> object links, in
        input order. Entities with non-finite poses are ignored (they are
        rejected later by `Scene.validate`).

    Raises:
        ValueError: a negative or non-finite distance, or an angle outside 0..pi.
    """
    for name, val in (("hh_distance", hh_distance), ("ho_distance", ho_distance)):
        if not (math.isfinite(val) and val >= 0.0):
            raise ValueError(f"{name} must be a finite distance >= 0 [m], got {val}")
    if not (math.isfinite(facing_angle) and 0.0 <= facing_angle <= math.pi):
        raise ValueError(f"facing_angle must be in 0..pi [rad], got {facing_angle}")

    def finite(e: Entity) -> bool:
        return math.isfinite(e.x) and math.isfinite(e.y) and math.isfinite(e.yaw)

    hs = [h for h in humans if finite(h)]
    os_ = [o for o in objects if finite(o)]
    out: list[Interaction] = []
    for i, a in enumerate(hs):
        for b in hs[i + 1:]:
            if (math.hypot(b.x - a.x, b.y - a.y) < hh_distance
                    and faces(a, b, facing_angle) and faces(b, a, facing_angle)):
                out.append(Interaction(a.id, b.id))
                out.append(Interaction(b.id, a.id))
    for h in hs:
        for o in os_:
            if math.hypot(o.x - h.x, o.y - h.y) < ho_distance and faces(h, o, facing_angle):
                out.append(Interaction(h.id, o.id))
    return tuple(out)


def with_inferred_interactions(scene: Scene, **rule: float) -> Scene:
    """`scene` with its interactions replaced by `infer_interactions(**rule)` of its entities."""
    return replace(scene, interactions=infer_interactions(scene.humans, scene.objects, **rule))


def link_agreement(scenes: Iterable[Scene], **rule: float) -> dict[str, float]:
    """Precision and recall of `infer_interactions(**rule)` against the scenes' own links.

    Links are compared as unordered pairs of entity ids (a conversation listed
    in both directions counts once) within each scene.
    """
    hits = inferred = given = 0
    for sc in scenes:
        truth = {frozenset((it.a, it.b)) for it in sc.interactions}
        found = {frozenset((it.a, it.b))
                 for it in infer_interactions(sc.humans, sc.objects, **rule)}
        hits += len(truth & found)
        inferred += len(found)
        given += len(truth)
    return {
        "precision": hits / inferred if inferred else math.nan,
        "recall": hits / given if given else math.nan,
        "links": given,
        "inferred": inferred,
    }
