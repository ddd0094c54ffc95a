"""geometry_msgs/TransformStamped <-> `sngnn_ros.estimator.frames.Transform2D`.

``TransformStamped``: ``header`` (``frame_id`` = the parent / target frame,
``stamp``), ``child_frame_id`` (the source frame), ``transform.translation``
(x, y, z) [m] and ``transform.rotation`` (quaternion x, y, z, w). The planar
part is kept: x, y and the yaw (`Transform2D.from_translation_quaternion`).
"""

from __future__ import annotations

from typing import Any

from sngnn_ros.estimator.frames import Transform2D, normalize_frame

from .classes import MessageClasses, ros_class
from .common import AdapterError, make_header, stamp_to_ns
from .geometry import yaw_to_quaternion

__all__ = ["transform2d_to_transform_stamped", "transform_stamped_to_2d"]


def transform_stamped_to_2d(msg: Any) -> Transform2D:
    """``T_parent_child`` of a TransformStamped, with its stamp [ns].

    Raises:
        AdapterError: NaN/inf in the translation, or a non-finite / zero quaternion.
    """
    t, q = msg.transform.translation, msg.transform.rotation
    try:
        return Transform2D.from_translation_quaternion(
            (t.x, t.y, t.z), (q.x, q.y, q.z, q.w), stamp_to_ns(msg.header.stamp))
    except ValueError as exc:
        raise AdapterError(f"transform '{msg.header.frame_id}' -> '{msg.child_frame_id}': "
                           f"{exc}") from exc


def transform2d_to_transform_stamped(transform: Transform2D, parent: str, child: str,
                                     classes: MessageClasses = ros_class) -> Any:
    """A TransformStamped ``parent -> child`` of a planar transform (z = 0, its stamp)."""
    vector = classes("geometry_msgs/msg/Vector3")
    return classes("geometry_msgs/msg/TransformStamped")(
        header=make_header(normalize_frame(parent), transform.stamp_ns, classes),
        child_frame_id=normalize_frame(child),
        transform=classes("geometry_msgs/msg/Transform")(
            translation=vector(x=float(transform.x), y=float(transform.y), z=0.0),
            rotation=yaw_to_quaternion(transform.yaw, classes)),
    )
