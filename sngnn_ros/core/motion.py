"""Walking people: the scene the network scores when people's velocities are known.

SocNav1 scenes are snapshots of people standing still, so the network has
never seen motion. A person walking at 1.3 m/s is, to it, a person standing
there. To put cost where a walker is about to be, the scene handed to the
network gets, for every person moving at least ``min_speed`` [m/s], ``steps``
extra person nodes on the path the person is walking: at

    p + v · t_k,   t_k = horizon_s · k / steps,   k = 1 .. steps

(constant velocity), each facing the person's own yaw, with no velocity and
no interactions. The network stays the source of the cost: the predicted
people are people to it, and the cost of one map grows only with the node
count (one graph, scored once per pose), not with the number of predicted
times. A person with zero or unknown velocity, or any scene with
``horizon_s == 0``, is scored exactly as before: the scene is returned
unchanged (the same object), so its scores are bit-identical.

The map is therefore "now plus the horizon": the cost of a walker's present
position and of the path they will cover in the next ``horizon_s`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .scene import Entity, Scene

__all__ = ["DEFAULT_HORIZON_S", "DEFAULT_MIN_SPEED", "DEFAULT_STEPS", "Motion", "movers",
           "with_predictions"]

DEFAULT_HORIZON_S = 1.2  # [s] chosen by `sngnn walkers` (docs/node.md, "Walking people")
DEFAULT_STEPS = 1  # predicted nodes per walker (at the horizon)
DEFAULT_MIN_SPEED = 0.2  # [m/s] slower people are standing (trackers jitter, people sway)


@dataclass(frozen=True)
class Motion:
    """How known velocities enter the scored scene (see the module docstring).

    Attributes:
        horizon_s: how far ahead people are predicted [s]; 0 = off (velocities unused).
        steps: predicted person nodes per moving person, evenly spaced over
            (0, horizon_s] (>= 1).
        min_speed: people slower than this [m/s] are treated as standing.
    """

    horizon_s: float = DEFAULT_HORIZON_S
    steps: int = DEFAULT_STEPS
    min_speed: float = DEFAULT_MIN_SPEED

    def __post_init__(self) -> None:
        if not (math.isfinite(self.horizon_s) and self.horizon_s >= 0):
            raise ValueError(f"horizon_s must be >= 0 [s], got {self.horizon_s}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {self.steps!r}")
        if not (math.isfinite(self.min_speed) and self.min_speed >= 0):
            raise ValueError(f"min_speed must be >= 0 [m/s], got {self.min_speed}")

    @classmethod
    def off(cls) -> Motion:
        return cls(horizon_s=0.0)


def movers(scene: Scene, motion: Motion) -> tuple[int, ...]:
    """Indices into ``scene.humans`` of the people treated as moving (none when off)."""
    if motion.horizon_s <= 0:
        return ()
    floor = max(motion.min_speed, 1e-9)
    return tuple(k for k, h in enumerate(scene.humans) if math.hypot(h.vx, h.vy) >= floor)


def with_predictions(scene: Scene, motion: Motion) -> Scene:
    """`scene` with the predicted person nodes of its moving people appended to its humans.

    Predicted people get fresh ids above every id in the scene, in the order
    (mover, step); the real people, objects, interactions and room are kept
    as they are. With nobody moving (or ``horizon_s == 0``) `scene` itself is
    returned.
    """
    moving = movers(scene, motion)
    if not moving:
        return scene
    next_id = 1 + max([0] + [e.id for e in scene.humans] + [e.id for e in scene.objects])
    extra: list[Entity] = []
    for k in moving:
        h = scene.humans[k]
        for step in range(1, motion.steps + 1):
            t = motion.horizon_s * step / motion.steps
            extra.append(Entity(next_id, h.x + h.vx * t, h.y + h.vy * t, h.yaw))
            next_id += 1
    return Scene(scene.humans + tuple(extra), scene.objects, scene.interactions, scene.room,
                 predicted=scene.predicted + len(extra))
