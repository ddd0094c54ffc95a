"""The QoS profiles of the estimator and its tools, named by intent (docs/node.md, "Topics").

Two deliveries, each depth 1 (the latest sample wins, nothing queues):
``LATCHED_QOS`` (RELIABLE + TRANSIENT_LOCAL: a late subscriber gets the last
sample, like map_server) and ``STREAM_QOS`` (RELIABLE + VOLATILE). The
estimator's names below say which one each of its topics uses.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["COMPLIANCE_QOS", "INPUT_QOS", "LATCHED_INPUT_QOS", "LATCHED_QOS", "MAP_QOS",
           "MAP_UPDATES_QOS", "STREAM_QOS"]

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

#: Inputs: best effort matches both reliable (`ros2 topic pub`) and best-effort
#: (sensor) publishers, and latched (transient-local) ones; depth 1: latest wins.
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: A second subscription on `room` and `objects` that receives the last sample
#: of a latched publisher that started earlier.
LATCHED_INPUT_QOS = LATCHED_QOS
#: Map-like output, as map_server: late subscribers (RViz, Nav2) get the last map.
MAP_QOS = LATCHED_QOS
#: The score at the robot pose: a plain reliable stream.
COMPLIANCE_QOS = STREAM_QOS
#: Partial map updates (``<map_topic>_updates``): each patches the map, so none may be
#: lost or replaced by the next: reliable, volatile, a queue of 10 (what a Nav2
#: StaticLayer subscribes them with).
MAP_UPDATES_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
