"""Shared pieces of the message adapters: the error type, stamps and headers.

`Stamped` (value + frame + stamp) is defined in the ROS-free `sngnn_ros.estimator.pipeline`
and re-exported here.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from sngnn_ros.estimator.pipeline import Stamped

__all__ = ["AdapterError", "Stamped", "header_of", "make_header", "ns_to_stamp", "stamp_to_ns"]

class AdapterError(ValueError):
    """A message that cannot be converted, with the reason (name the field and the value)."""


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def header_of(header: Header, what: str) -> tuple[str, int]:
    """(frame_id, stamp_ns) of a header; `AdapterError` when the frame is empty."""
    frame = header.frame_id.strip()
    if not frame:
        raise AdapterError(f"{what}: header.frame_id is empty (every input must name its frame)")
    return frame, stamp_to_ns(header.stamp)


def make_header(frame_id: str, stamp_ns: int) -> Header:
    return Header(frame_id=frame_id, stamp=ns_to_stamp(stamp_ns))


def finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)
