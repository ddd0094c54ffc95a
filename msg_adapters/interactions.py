"""Explicit interactions: std_msgs/Int32MultiArray of index pairs <-> `InteractionRef`.

Encoding (flat ``data``, two numbers per interaction, no layout needed)::

    data = [p0, t0, p1, t1, ...]

- ``p`` is an index into the ``people`` PoseArray (>= 0);
- ``t >= 0`` is another person, ``people[t]`` (a human-human interaction,
  listing it once is enough);
- ``t < 0`` is an object, ``objects[-t - 1]`` (``-1`` is objects[0], ``-2``
  objects[1], ...), so object references do not shift when people come and go.

Example: people 0 and 1 talk, person 2 watches objects[0]::

    ros2 topic pub /interactions std_msgs/msg/Int32MultiArray "{data: [0, 1, 2, -1]}"

Indices refer to the people/objects messages in use when the map is made;
out-of-range pairs are dropped with a warning at that point. The message has
no header: it carries no frame and ages from its arrival.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sngnn_ros.estimator.pipeline import InteractionRef

from .classes import MessageClasses, ros_class
from .common import AdapterError

__all__ = ["interactions_from_msg", "interactions_to_msg"]


def interactions_from_msg(msg: Any,
                          what: str = "interactions") -> tuple[InteractionRef, ...]:
    """Decode index pairs (see module doc); `AdapterError` on an odd length or a bad pair."""
    data = [int(v) for v in msg.data]
    if len(data) % 2:
        raise AdapterError(
            f"{what}: data must hold pairs (person, target), got {len(data)} numbers"
        )
    out = []
    for k in range(0, len(data), 2):
        p, t = data[k], data[k + 1]
        if p < 0:
            raise AdapterError(f"{what}: pair {k // 2} ({p}, {t}): the first index must be a "
                               "person (>= 0)")
        if p == t:
            raise AdapterError(f"{what}: pair {k // 2} ({p}, {t}) links a person to itself")
        out.append(InteractionRef(p, t, False) if t >= 0 else InteractionRef(p, -t - 1, True))
    return tuple(out)


def interactions_to_msg(refs: Sequence[InteractionRef],
                        classes: MessageClasses = ros_class) -> Any:
    """The std_msgs/Int32MultiArray of explicit interactions (see module doc)."""
    data: list[int] = []
    for r in refs:
        data += [r.person, -r.other - 1 if r.other_is_object else r.other]
    return classes("std_msgs/msg/Int32MultiArray")(data=data)
