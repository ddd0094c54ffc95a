"""`sngnn_ros.estimator.health.Status` -> diagnostic_msgs/DiagnosticArray (/diagnostics)."""

from __future__ import annotations

from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from sngnn_ros.estimator.health import Status

from .common import make_header

__all__ = ["statuses_to_diagnostic_array"]


def statuses_to_diagnostic_array(statuses: Sequence[Status], node_name: str,
                                 stamp_ns: int) -> DiagnosticArray:
    """One DiagnosticStatus per concern, named ``<node_name>: <concern>`` (aggregators group
    by that prefix); ``hardware_id`` is the node name."""
    msg = DiagnosticArray(header=make_header("", stamp_ns))
    for s in statuses:
        msg.status.append(DiagnosticStatus(
            level=bytes([s.level]), name=f"{node_name}: {s.name}", message=s.message,
            hardware_id=node_name,
            values=[KeyValue(key=k, value=v) for k, v in s.values.items()]))
    return msg
