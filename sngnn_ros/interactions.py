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

How well the defaults (1.6 m, 1.2 m, 45 deg) recover the hand-made links of
SocNav1's development split: precision 0.74, recall 0.50 (pairs, either
direction). SocNav1's generator places a partner straight ahead (facing error
~0) at up to ~3.5 m; wider distances raise recall at the cost of precision
(2.0 m / 1.5 m / 30 deg: 0.81 / 0.64; 3.0 m / 2.0 m / 45 deg: 0.64 / 0.86).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .scene import Entity, Interaction

__all__ = ["faces", "infer_interactions"]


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
    hh_distance: float = 1.6,
    ho_distance: float = 1.2,
    facing_angle: float = math.radians(45.0),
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
