"""Shared pieces of the message adapters: the error type, stamps and headers.

`Stamped` (value + frame + stamp) is defined in the ROS-free `sngnn_ros.estimator.pipeline`
and re-exported here.
"""

from __future__ import annotations

import math
from typing import Any

from sngnn_ros.estimator.pipeline import Stamped

from .classes import MessageClasses, ros_class

__all__ = ["AdapterError", "Stamped", "header_of", "make_header", "ns_to_stamp", "stamp_to_ns"]

class AdapterError(ValueError):
    """A message that cannot be converted, with the reason (name the field and the value)."""


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int, classes: MessageClasses = ros_class) -> Any:
    """Integer nanoseconds (>= 0) -> builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return classes("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)


def header_of(header: Any, what: str) -> tuple[str, int]:
    """(frame_id, stamp_ns) of a header; `AdapterError` when the frame is empty."""
    frame = header.frame_id.strip()
    if not frame:
        raise AdapterError(f"{what}: header.frame_id is empty (every input must name its frame)")
    return frame, stamp_to_ns(header.stamp)


def make_header(frame_id: str, stamp_ns: int, classes: MessageClasses = ros_class) -> Any:
    """A std_msgs/Header of `frame_id` at `stamp_ns` [ns]."""
    return classes("std_msgs/msg/Header")(frame_id=frame_id,
                                          stamp=ns_to_stamp(stamp_ns, classes))


def finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)
