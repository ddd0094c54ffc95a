"""ROS4HRI (REP 155, hri_msgs): tracked person ids, their ``person_<id>`` frames, groups.

Messages (hri_msgs, imported by the caller): ``IdsList`` (``header``, ``string[] ids``)
on ``/humans/persons/tracked`` lists every currently tracked person; each person's
pose is the tf frame ``person_<id>`` (REP 155: x forward, the way the person
faces); ``Group`` (``header``, ``group_id``, ``string[] members``) on
``/humans/interactions/groups`` is one group of interacting persons.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sngnn_ros.estimator.frames import FrameError, FrameTransformer, normalize_frame
from sngnn_ros.estimator.tracks import Observation

from .common import AdapterError, Stamped, stamp_to_ns

__all__ = ["PERSON_FRAME_PREFIX", "group_to_members", "ids_list_to_ids", "person_frame",
           "person_id_of_frame", "person_observations"]

PERSON_FRAME_PREFIX = "person_"


def person_frame(person_id: str) -> str:
    """The tf frame of a tracked person: ``person_<id>`` (REP 155)."""
    return PERSON_FRAME_PREFIX + person_id


def person_id_of_frame(frame: str) -> str | None:
    """The id of a ``person_<id>`` frame (`person_frame`'s inverse); None for other frames."""
    frame = normalize_frame(frame)
    if frame.startswith(PERSON_FRAME_PREFIX) and len(frame) > len(PERSON_FRAME_PREFIX):
        return frame[len(PERSON_FRAME_PREFIX):]
    return None


def _clean_ids(ids: Sequence[str], what: str) -> tuple[str, ...]:
    out = []
    for k, i in enumerate(ids):
        i = str(i).strip()
        if not i:
            raise AdapterError(f"{what}[{k}] is an empty id")
        out.append(i)
    return tuple(dict.fromkeys(out))  # repeated ids once, first order kept


def ids_list_to_ids(msg: Any, what: str = "IdsList") -> Stamped[tuple[str, ...]]:
    """The tracked ids of an hri_msgs/IdsList, with its (normalised) frame and stamp.

    The frame may be empty (the ids carry no geometry). Raises `AdapterError` on an empty id.
    """
    return Stamped(_clean_ids(msg.ids, f"{what}.ids"), normalize_frame(msg.header.frame_id),
                   stamp_to_ns(msg.header.stamp))


def group_to_members(msg: Any, what: str = "Group") -> Stamped[tuple[str, tuple[str, ...]]]:
    """(group_id, member ids) of an hri_msgs/Group; `AdapterError` on an empty id."""
    gid = str(msg.group_id).strip()
    if not gid:
        raise AdapterError(f"{what}.group_id is empty")
    return Stamped((gid, _clean_ids(msg.members, f"{what}.members")),
                   normalize_frame(msg.header.frame_id), stamp_to_ns(msg.header.stamp))


def person_observations(ids: Sequence[str], transformer: FrameTransformer,
                        stamp_ns: int) -> tuple[Stamped[tuple[Observation, ...]], list[FrameError]]:
    """Each person's pose from its ``person_<id>`` frame, in the transformer's target frame.

    Uses the same safe lookup (and fall-back) as every other input. A person
    whose frame cannot be looked up is left out and its `FrameError` returned
    (its ``source`` is the person's frame: `person_id_of_frame` gives the id;
    the tracker keeps such a listed person's last pose, see `Tracker.update`).

    Returns:
        (observations with their yaw, in ``transformer.target`` at `stamp_ns`; errors).
    """
    out: list[Observation] = []
    errors: list[FrameError] = []
    for pid in ids:
        try:
            t = transformer.lookup(person_frame(pid), stamp_ns).transform
        except FrameError as err:
            errors.append(err)
            continue
        out.append(Observation(pid, t.x, t.y, t.yaw))
    return Stamped(tuple(out), transformer.target, stamp_ns), errors
