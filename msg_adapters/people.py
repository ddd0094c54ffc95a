"""people_msgs/People -> `estimator.tracks.Observation`s (people_msgs is imported by the caller),
and named tracks -> people_msgs/People (`people_message_maker`, for the soak and the crowd
replay, which publish people as a tracker does).

Fields read (people_msgs, wg-perception/people): ``People.header``,
``People.people[k]``: ``name`` (the track id), ``position`` (geometry_msgs/Point,
[m]), ``velocity`` (geometry_msgs/Point, [m/s], in the header's frame),
``reliability``, ``tagnames`` / ``tags`` (not used). There is no orientation:
the tracker picks the heading (`sngnn_ros.estimator.tracks`). Some simulators put the
yaw [rad] in ``position.z``; ``yaw_from_z=True`` reads it from there.
A person with an empty ``name`` is not tracked across messages.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from typing import Any

from sngnn_ros.estimator.frames import normalize_frame
from sngnn_ros.estimator.tracks import Observation

from .common import AdapterError, Stamped, finite, header_of, make_header

__all__ = ["people_message_maker", "people_to_observations"]


def people_message_maker(what: str) -> tuple[type, Callable[..., Any]]:
    """people_msgs' People class, imported now by name as the node imports it (an optional
    package: `MessagePackageMissing` names it, for `what`), and a function
    ``(names, rows, frame_id, stamp_ns) -> People`` of named tracks, each row
    ``(x, y, vx, vy)`` [m, m/s], reliability 1, no orientation."""
    from geometry_msgs.msg import Point

    from .registry import people_input

    kind = people_input("people_msgs")
    people_cls = kind.message_type(what)
    person_cls = importlib.import_module(kind.module).Person

    def message(names: Sequence[str], rows: Sequence[Sequence[float]], frame_id: str,
                stamp_ns: int) -> Any:
        return people_cls(header=make_header(frame_id, stamp_ns), people=[
            person_cls(name=n, position=Point(x=float(r[0]), y=float(r[1])),
                       velocity=Point(x=float(r[2]), y=float(r[3])), reliability=1.0)
            for n, r in zip(names, rows, strict=True)])

    return people_cls, message


def people_to_observations(msg: Any, what: str = "People", yaw_from_z: bool = False,
                           min_reliability: float = 0.0,
                           zero_velocity_unknown: bool = False) -> Stamped[tuple[Observation, ...]]:
    """The people of a people_msgs/People message, in its header's frame.

    Args:
        yaw_from_z: take the facing yaw [rad] from ``position.z``.
        min_reliability: people with a lower ``reliability`` are left out.
        zero_velocity_unknown: a velocity of exactly (0, 0) means the tracker does not
            fill it (many do not): the observation's velocity is None, so the tracker
            estimates it from successive positions of the same name.

    Raises:
        AdapterError: an empty frame, NaN/inf in a position or velocity (the whole
            message is rejected; the error names the index and the name), or a name
            given twice.
    """
    frame, stamp = header_of(msg.header, what)
    out: list[Observation] = []
    names: set[str] = set()
    for k, p in enumerate(msg.people):
        pos, vel = p.position, p.velocity
        label = f"{what}.people[{k}] ({p.name!r})"
        if not finite(pos.x, pos.y, vel.x, vel.y) or (yaw_from_z and not finite(pos.z)):
            raise AdapterError(f"{label}: NaN/inf in position {(pos.x, pos.y, pos.z)} or "
                               f"velocity {(vel.x, vel.y)}")
        if p.name:
            if p.name in names:
                raise AdapterError(f"{label}: name given twice in one message")
            names.add(p.name)
        if float(p.reliability) < min_reliability:
            continue
        yaw = math.atan2(math.sin(pos.z), math.cos(pos.z)) if yaw_from_z else None
        vx, vy = float(vel.x), float(vel.y)
        if zero_velocity_unknown and vx == 0.0 and vy == 0.0:
            out.append(Observation(p.name, float(pos.x), float(pos.y), yaw))
        else:
            out.append(Observation(p.name, float(pos.x), float(pos.y), yaw, vx, vy))
    return Stamped(tuple(out), normalize_frame(frame), stamp)
