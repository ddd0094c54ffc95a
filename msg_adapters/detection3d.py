"""vision_msgs/Detection3DArray -> `estimator.tracks.Observation`s (vision_msgs imported by
the caller).

Fields read (vision_msgs 4.x, Jazzy): ``Detection3DArray.header`` (the frame of
every box) and ``detections[k]``: ``results[j].hypothesis.class_id`` /
``.score``, ``bbox.center`` (geometry_msgs/Pose: the position [m], and the box
yaw), ``id`` (the tracking id; '' = not tracked). ``results[j].pose`` is not
used: the position is the box centre.

A detection is kept when one of its hypotheses has a class in `classes` (any
class when `classes` is empty) with ``score >= min_score``. People's boxes say
nothing about the way they face, so the yaw is left unknown unless
``yaw_from_box`` (objects: a table's box is aligned with the table). Velocity is
not in the message: `sngnn_ros.estimator.tracks.Tracker` estimates it from successive
positions of the same ``id`` (``velocity_from_positions``).
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from sngnn_ros.estimator.frames import normalize_frame
from sngnn_ros.estimator.tracks import Observation

from .common import AdapterError, Stamped, finite, header_of
from .geometry import quaternion_to_yaw

__all__ = ["detections_to_observations"]


def detections_to_observations(msg: Any, classes: Collection[str] = (), min_score: float = 0.0,
                               yaw_from_box: bool = False, what: str = "Detection3DArray",
                               ) -> Stamped[tuple[Observation, ...]]:
    """The detections of the wanted classes, in the array header's frame.

    Raises:
        AdapterError: an empty frame, NaN/inf in a kept box centre, a bad box
            quaternion with `yaw_from_box`, or a tracking id given twice.
    """
    frame, stamp = header_of(msg.header, what)
    wanted = {c.strip() for c in classes if c.strip()}
    out: list[Observation] = []
    ids: set[str] = set()
    for k, det in enumerate(msg.detections):
        label = f"{what}.detections[{k}] (id {det.id!r})"
        if not any((not wanted or r.hypothesis.class_id in wanted)
                   and float(r.hypothesis.score) >= min_score for r in det.results):
            continue
        c = det.bbox.center
        if not finite(c.position.x, c.position.y):
            raise AdapterError(f"{label}: NaN/inf box centre {(c.position.x, c.position.y)}")
        if det.id:
            if det.id in ids:
                raise AdapterError(f"{label}: id given twice in one message")
            ids.add(det.id)
        yaw = quaternion_to_yaw(c.orientation, f"{label}.bbox.center") if yaw_from_box else None
        out.append(Observation(det.id, float(c.position.x), float(c.position.y), yaw))
    return Stamped(tuple(out), normalize_frame(frame), stamp)
