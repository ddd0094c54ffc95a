"""A node spun by an executor on a daemon thread of its own (the soak's and the crowd replay's
client nodes, which publish from the main thread and receive in the background)."""

from __future__ import annotations

import threading
from typing import Any

__all__ = ["spin_in_thread"]


def spin_in_thread(node: Any) -> Any:
    """A SingleThreadedExecutor spinning `node` on a daemon thread; shut it down with
    ``executor.shutdown(timeout_sec=...)``. An exception from a shutdown race ends the
    thread quietly."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:
        try:
            executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races
            pass

    threading.Thread(target=spin, daemon=True, name=f"spin-{node.get_name()}").start()
    return executor
