"""`sngnn_ros.estimator.health.Status` -> diagnostic_msgs/DiagnosticArray (/diagnostics)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sngnn_ros.estimator.health import Status

from .classes import MessageClasses, ros_class
from .common import make_header

__all__ = ["statuses_to_diagnostic_array"]


def statuses_to_diagnostic_array(statuses: Sequence[Status], node_name: str, stamp_ns: int,
                                 classes: MessageClasses = ros_class) -> Any:
    """One DiagnosticStatus per concern, named ``<node_name>: <concern>`` (aggregators group
    by that prefix); ``hardware_id`` is the node name."""
    status, key_value = (classes(f"diagnostic_msgs/msg/{t}") for t in ("DiagnosticStatus",
                                                                         "KeyValue"))
    return classes("diagnostic_msgs/msg/DiagnosticArray")(
        header=make_header("", stamp_ns, classes),
        status=[status(level=bytes([s.level]), name=f"{node_name}: {s.name}",
                       message=s.message, hardware_id=node_name,
                       values=[key_value(key=k, value=v) for k, v in s.values.items()])
                for s in statuses])
