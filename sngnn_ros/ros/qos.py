"""The estimator's QoS profiles, named by intent (see docs/node.md, "Topics")."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["COMPLIANCE_QOS", "INPUT_QOS", "LATCHED_INPUT_QOS", "MAP_QOS"]

#: Inputs: best effort matches both reliable (`ros2 topic pub`) and best-effort
#: (sensor) publishers, and latched (transient-local) ones; depth 1: latest wins.
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: A second subscription on `room` and `objects` that receives the last sample
#: of a latched (RELIABLE + TRANSIENT_LOCAL) publisher that started earlier.
LATCHED_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Map-like output, as map_server: late subscribers (RViz, Nav2) get the last map.
MAP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The score at the robot pose: a plain reliable stream.
COMPLIANCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
