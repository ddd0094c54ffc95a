"""Robot pose messages -> (x [m], y [m], yaw [rad]) in the message's frame.

- ``geometry_msgs/PoseStamped``: `sngnn_ros.msg_adapters.geometry.pose_stamped_to_xyyaw`.
- ``geometry_msgs/PoseWithCovarianceStamped`` (AMCL's ``amcl_pose``, a
  localisation's ``pose``): ``header`` + ``pose.pose``; the covariance is not used.
- ``nav_msgs/Odometry`` (``odom``, robot_localization's ``odometry/filtered``):
  ``header.frame_id`` (e.g. ``odom``) is the frame of ``pose.pose``, the pose of
  ``child_frame_id`` (e.g. ``base_link``); the twist is not used.
"""

from __future__ import annotations

from typing import Any

from sngnn_ros.estimator.frames import normalize_frame

from .common import Stamped, header_of
from .geometry import pose_to_xyyaw

__all__ = ["odometry_to_xyyaw", "pose_with_covariance_to_xyyaw"]


def pose_with_covariance_to_xyyaw(
        msg: Any,
        what: str = "PoseWithCovarianceStamped") -> Stamped[tuple[float, float, float]]:
    """(x, y, yaw) of ``msg.pose.pose`` with the header's frame (no leading '/') and stamp.

    Raises:
        AdapterError: an empty frame, NaN/inf, or a bad quaternion.
    """
    frame, stamp = header_of(msg.header, what)
    return Stamped(pose_to_xyyaw(msg.pose.pose, what), normalize_frame(frame), stamp)


def odometry_to_xyyaw(msg: Any, what: str = "Odometry") -> Stamped[tuple[float, float, float]]:
    """(x, y, yaw) of the robot (``child_frame_id``) in ``header.frame_id``, with the stamp.

    Raises:
        AdapterError: an empty frame, NaN/inf, or a bad quaternion.
    """
    frame, stamp = header_of(msg.header, what)
    return Stamped(pose_to_xyyaw(msg.pose.pose, what), normalize_frame(frame), stamp)
