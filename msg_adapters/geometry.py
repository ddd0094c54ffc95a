"""geometry_msgs <-> plain poses: yaw from quaternions, PoseArray, PoseStamped, PolygonStamped.

All positions are [m], yaws [rad], REP 103 (x forward, y left, yaw
counter-clockwise from +x). Only x, y and the yaw are used; z, roll and pitch
are dropped (the scene is planar).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sngnn_ros.core.scene import Entity, polygon_problem

from .classes import MessageClasses, ros_class
from .common import AdapterError, Stamped, finite, header_of, make_header

__all__ = [
    "QUATERNION_TOLERANCE",
    "entities_to_pose_array",
    "polygon_to_room",
    "pose_array_to_entities",
    "pose_stamped_to_xyyaw",
    "pose_to_xyyaw",
    "quaternion_to_yaw",
    "planar_pose",
    "room_to_polygon",
    "xyyaw_to_pose_stamped",
    "yaw_to_quaternion",
]

#: A quaternion whose norm differs from 1 by more than this is rejected.
QUATERNION_TOLERANCE = 1e-2


def quaternion_to_yaw(q: Any, what: str = "orientation") -> float:
    """Yaw [rad] (rotation about z, in (-pi, pi]) of a unit quaternion.

    Raises:
        AdapterError: NaN/inf components, or a norm not within
            `QUATERNION_TOLERANCE` of 1 (the all-zero quaternion included).
    """
    x, y, z, w = q.x, q.y, q.z, q.w
    if not finite(x, y, z, w):
        raise AdapterError(f"{what}: quaternion has NaN/inf components {(x, y, z, w)}")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise AdapterError(
            f"{what}: quaternion {(x, y, z, w)} is not a unit quaternion (norm {norm:.4g})"
        )
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_to_quaternion(yaw: float, classes: MessageClasses = ros_class) -> Any:
    """The rotation by `yaw` [rad] about z (geometry_msgs/Quaternion)."""
    return classes("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(0.5 * yaw),
                                                   w=math.cos(0.5 * yaw))


def planar_pose(x: float, y: float, yaw: float, classes: MessageClasses = ros_class,
                z: float = 0.0) -> Any:
    """The geometry_msgs/Pose at (x, y, z) [m] facing `yaw` [rad]."""
    return classes("geometry_msgs/msg/Pose")(
        position=classes("geometry_msgs/msg/Point")(x=float(x), y=float(y), z=float(z)),
        orientation=yaw_to_quaternion(yaw, classes))


def pose_to_xyyaw(pose: Any, what: str = "pose") -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) of a Pose; `AdapterError` on NaN/inf or a bad quaternion."""
    p = pose.position
    if not finite(p.x, p.y):
        raise AdapterError(f"{what}: position has NaN/inf {(p.x, p.y)}")
    return float(p.x), float(p.y), quaternion_to_yaw(pose.orientation, what)


def pose_array_to_entities(msg: Any, what: str = "PoseArray",
                           first_id: int = 0) -> Stamped[tuple[Entity, ...]]:
    """People or objects from a PoseArray: entity k has id ``first_id + k``.

    Raises:
        AdapterError: an empty frame_id, or any pose with NaN/inf or a bad
            quaternion (the whole message is rejected; the error names the index).
    """
    frame, stamp = header_of(msg.header, what)
    ents = tuple(
        Entity(first_id + k, *pose_to_xyyaw(p, f"{what}.poses[{k}]"))
        for k, p in enumerate(msg.poses)
    )
    return Stamped(ents, frame, stamp)


def entities_to_pose_array(entities: Sequence[Entity], frame_id: str, stamp_ns: int,
                           classes: MessageClasses = ros_class) -> Any:
    """A geometry_msgs/PoseArray of the entities' poses (planar, z = 0)."""
    return classes("geometry_msgs/msg/PoseArray")(
        header=make_header(frame_id, stamp_ns, classes),
        poses=[planar_pose(e.x, e.y, e.yaw, classes) for e in entities],
    )


def pose_stamped_to_xyyaw(msg: Any,
                          what: str = "PoseStamped") -> Stamped[tuple[float, float, float]]:
    """(x, y, yaw) of a PoseStamped with its frame and stamp."""
    frame, stamp = header_of(msg.header, what)
    return Stamped(pose_to_xyyaw(msg.pose, what), frame, stamp)


def xyyaw_to_pose_stamped(x: float, y: float, yaw: float, frame_id: str,
                          stamp_ns: int, classes: MessageClasses = ros_class) -> Any:
    """A geometry_msgs/PoseStamped of (x [m], y [m], yaw [rad])."""
    return classes("geometry_msgs/msg/PoseStamped")(
        header=make_header(frame_id, stamp_ns, classes), pose=planar_pose(x, y, yaw, classes))


def polygon_to_room(msg: Any,
                    what: str = "PolygonStamped") -> Stamped[NDArray[np.float64]]:
    """The room boundary (M, 2) [m], closed or not, from a PolygonStamped.

    Raises:
        AdapterError: an empty frame, NaN/inf points, fewer than 3 distinct
            corners, or zero area (collinear points).
    """
    frame, stamp = header_of(msg.header, what)
    pts = np.array([(p.x, p.y) for p in msg.polygon.points], dtype=np.float64).reshape(-1, 2)
    problem = polygon_problem(pts)
    if problem is not None:
        raise AdapterError(f"{what}: {problem}")
    return Stamped(pts, frame, stamp)


def room_to_polygon(room: NDArray[np.float64], frame_id: str, stamp_ns: int,
                    classes: MessageClasses = ros_class) -> Any:
    """A geometry_msgs/PolygonStamped of the room's corners (M, 2) [m]."""
    pts = np.asarray(room, dtype=np.float64).reshape(-1, 2)
    point = classes("geometry_msgs/msg/Point32")
    return classes("geometry_msgs/msg/PolygonStamped")(
        header=make_header(frame_id, stamp_ns, classes),
        polygon=classes("geometry_msgs/msg/Polygon")(
            points=[point(x=float(x), y=float(y), z=0.0) for x, y in pts]),
    )
