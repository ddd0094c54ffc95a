"""Where the adapters get the message classes they build: rclpy's by default.

Every function here that builds a message takes ``classes``, a lookup from a
ROS type name (``'geometry_msgs/msg/Point'``) to something that is called with
the fields as keywords and carries the type's constants (``Marker.ADD``).
`ros_class` (the default) imports the rclpy class; `sngnn bag` passes one that
builds the classes of its rosbags typestore (`sngnn_ros.offline.bag.types`), so
the same code writes the node's messages into a bag without ROS installed.
Modules of this package import no message package at import time.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import cache
from typing import Any

__all__ = ["MessageClasses", "ros_class"]

#: ROS type name ('pkg/msg/Type') -> a callable building that message from keyword fields
MessageClasses = Callable[[str], Any]


@cache
def ros_class(name: str) -> Any:
    """The rclpy class of ``'pkg/msg/Type'`` (imported now; `ImportError` when missing)."""
    package, kind, type_name = name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), type_name)
